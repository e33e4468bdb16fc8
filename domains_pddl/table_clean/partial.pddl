; Table Clean, partial domain: exactly what the method is given.
; Types, the goal predicates (with classifiers in envs2d.table_clean), and every controller as an
; action with its typed parameters and an empty precondition and effect. No dynamic predicate:
; learning invents those. (This domain has no static predicates.)
(define (domain table-clean)
  (:requirements :strips :typing)
  (:types robot toy box towel table - object)
  (:predicates
    ; goal predicates
    (in-box ?t - toy ?b - box)
    (clean ?tab - table)
    (towel-in-box ?w - towel ?b - box))

  (:action pick-toy-from-table
    :parameters (?r - robot ?t - toy ?tab - table)
    :precondition (and)
    :effect (and))

  (:action place-toy-in-box
    :parameters (?r - robot ?t - toy ?b - box)
    :precondition (and)
    :effect (and))

  (:action pull-box
    :parameters (?r - robot ?b - box)
    :precondition (and)
    :effect (and))

  (:action push-box
    :parameters (?r - robot ?b - box)
    :precondition (and)
    :effect (and))

  (:action pick-towel-from-box
    :parameters (?r - robot ?w - towel ?b - box)
    :precondition (and)
    :effect (and))

  (:action place-towel-in-box
    :parameters (?r - robot ?w - towel ?b - box)
    :precondition (and)
    :effect (and))

  (:action wipe-table
    :parameters (?r - robot ?w - towel ?tab - table)
    :precondition (and)
    :effect (and)))
