; Test distribution: every toy already in the box; only the towel and the wipe remain.
(define (problem table-clean-test-3toys-all-boxed)
  (:domain table-clean)
  (:objects robby - robot toy1 toy2 toy3 - toy box1 - box towel1 - towel table1 - table)
  (:init (hand-empty robby) (in-box toy1 box1) (in-box toy2 box1) (in-box toy3 box1)
         (towel-in-box towel1 box1))
  (:goal (and (in-box toy1 box1) (in-box toy2 box1) (in-box toy3 box1) (clean table1) (towel-in-box towel1 box1))))
