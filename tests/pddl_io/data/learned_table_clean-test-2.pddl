; A test task for the learned Table Clean domain, exported by LearnedModel.export_pddl; regenerate with
; tests/pddl_io/data/make_learned_table_clean.py (its docstring says how it was learned).
(define (problem test-2)
  (:domain table-clean-learned)
  (:objects robby - robot toy1 toy2 toy3 - toy box1 - box towel1 - towel table1 - table)
  (:init
    (q-held robby toy1)
    (q-near robby box1)
    (q-ontable toy2 table1)
    (q-ontable toy3 table1)
    (towel-in-box towel1 box1))
  (:goal (and
           (in-box toy1 box1)
           (in-box toy2 box1)
           (in-box toy3 box1)
           (clean table1)
           (towel-in-box towel1 box1))))
