; Packing, partial domain: exactly what the method is given (types, the goal predicate, every
; controller as an action with typed parameters and no precondition or effect).
(define (domain packing)
  (:requirements :strips :typing)
  (:types robot box item - object)
  (:predicates
    ; goal predicate (given with a classifier)
    (packed ?i - item))

  (:action pick
    :parameters (?r - robot ?i - item)
    :precondition (and)
    :effect (and))

  (:action place-left
    :parameters (?r - robot ?i - item ?b - box)
    :precondition (and)
    :effect (and))

  (:action place-right
    :parameters (?r - robot ?i - item ?b - box)
    :precondition (and)
    :effect (and))

  (:action widen-left
    :parameters (?r - robot ?b - box)
    :precondition (and)
    :effect (and))

  (:action widen-right
    :parameters (?r - robot ?b - box)
    :precondition (and)
    :effect (and)))
