; A learned Table Clean domain, exported by LearnedModel.export_pddl; regenerate with
; tests/pddl_io/data/make_learned_table_clean.py (its docstring says how it was learned).
(define (domain table-clean-learned)
  (:requirements
    :conditional-effects :derived-predicates :existential-preconditions :negative-preconditions
    :strips :typing :universal-preconditions)
  (:types robot toy box towel table)
  (:predicates
    (clean ?a0 - table)
    (in-box ?a0 - toy ?a1 - box)
    (q-free ?x0 - robot)
    (q-free-exists0-not)
    (q-held ?x0 - robot ?x1 - toy)
    (q-held-forall1-not ?x0 - robot)
    (q-near ?x0 - robot ?x1 - box)
    (q-near-exists1-not ?x0 - robot)
    (q-ontable ?x0 - toy ?x1 - table)
    (q-ontable-forall0-not ?x1 - table)
    (q-towelheld ?x0 - robot ?x1 - towel)
    (towel-in-box ?a0 - towel ?a1 - box))
  (:derived (q-free-exists0-not)
    (exists (?x0 - robot) (not (q-free ?x0))))
  (:derived (q-held-forall1-not ?x0 - robot)
    (forall (?x1 - toy) (not (q-held ?x0 ?x1))))
  (:derived (q-near-exists1-not ?x0 - robot)
    (exists (?x1 - box) (not (q-near ?x0 ?x1))))
  (:derived (q-ontable-forall0-not ?x1 - table)
    (forall (?x0 - toy) (not (q-ontable ?x0 ?x1))))
  (:action pick-toy-from-table
    :parameters (?r - robot ?t - toy ?tab - table)
    :precondition (and (q-free ?r) (q-held-forall1-not ?r) (q-ontable ?t ?tab))
    :effect (and
              (q-held ?r ?t)
              (not (q-free ?r))
              (not (q-ontable ?t ?tab))
              (forall (?o - toy) (not (q-held ?r ?o)))))
  (:action place-toy-in-box
    :parameters (?r - robot ?t - toy ?b - box)
    :precondition (and (q-free-exists0-not) (q-held ?r ?t))
    :effect (and (in-box ?t ?b) (q-free ?r) (not (q-held ?r ?t))))
  (:action pull-box
    :parameters (?r - robot ?b - box)
    :precondition (and (q-held-forall1-not ?r) (q-near-exists1-not ?r))
    :effect (q-near ?r ?b))
  (:action push-box
    :parameters (?r - robot ?b - box)
    :precondition (and (q-free-exists0-not) (q-held-forall1-not ?r) (q-near ?r ?b))
    :effect (not (q-near ?r ?b)))
  (:action pick-towel-from-box
    :parameters (?r - robot ?w - towel ?b - box)
    :precondition (and (q-free ?r) (q-held-forall1-not ?r) (q-near ?r ?b) (towel-in-box ?w ?b))
    :effect (and (q-towelheld ?r ?w) (not (q-free ?r)) (not (towel-in-box ?w ?b))))
  (:action place-towel-in-box
    :parameters (?r - robot ?w - towel ?b - box)
    :precondition (and
                    (q-free-exists0-not)
                    (q-held-forall1-not ?r)
                    (q-near ?r ?b)
                    (q-towelheld ?r ?w))
    :effect (and (q-free ?r) (towel-in-box ?w ?b) (not (q-towelheld ?r ?w))))
  (:action wipe-table
    :parameters (?r - robot ?w - towel ?tab - table)
    :precondition (and
                    (q-free-exists0-not)
                    (q-held-forall1-not ?r)
                    (q-near-exists1-not ?r)
                    (q-ontable-forall0-not ?tab)
                    (q-towelheld ?r ?w))
    :effect (clean ?tab)))
