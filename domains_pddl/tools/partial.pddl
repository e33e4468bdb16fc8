; Tools, partial domain: exactly what the method is given (types, the static and goal predicates,
; every controller as an action with typed parameters and no precondition or effect).
(define (domain tools)
  (:requirements :strips :typing)
  (:types robot bolt screw nail wrench screwdriver hammer contraption - object)
  (:predicates
    ; static predicate (given, classifier reads only the point sets)
    (fits ?sd - screwdriver ?s - screw)
    ; goal predicates (given with classifiers)
    (bolt-fastened ?b - bolt ?c - contraption)
    (screw-fastened ?s - screw ?c - contraption)
    (nail-fastened ?n - nail ?c - contraption))

  (:action pick-bolt
    :parameters (?r - robot ?b - bolt)
    :precondition (and)
    :effect (and))

  (:action pick-screw
    :parameters (?r - robot ?s - screw)
    :precondition (and)
    :effect (and))

  (:action pick-nail
    :parameters (?r - robot ?n - nail)
    :precondition (and)
    :effect (and))

  (:action pick-wrench
    :parameters (?r - robot ?w - wrench)
    :precondition (and)
    :effect (and))

  (:action pick-screwdriver
    :parameters (?r - robot ?sd - screwdriver)
    :precondition (and)
    :effect (and))

  (:action pick-hammer
    :parameters (?r - robot ?h - hammer)
    :precondition (and)
    :effect (and))

  (:action place-bolt
    :parameters (?r - robot ?b - bolt ?c - contraption)
    :precondition (and)
    :effect (and))

  (:action place-screw
    :parameters (?r - robot ?s - screw ?c - contraption)
    :precondition (and)
    :effect (and))

  (:action place-nail
    :parameters (?r - robot ?n - nail ?c - contraption)
    :precondition (and)
    :effect (and))

  (:action put-down-wrench
    :parameters (?r - robot ?w - wrench)
    :precondition (and)
    :effect (and))

  (:action put-down-screwdriver
    :parameters (?r - robot ?sd - screwdriver)
    :precondition (and)
    :effect (and))

  (:action put-down-hammer
    :parameters (?r - robot ?h - hammer)
    :precondition (and)
    :effect (and))

  (:action fasten-bolt
    :parameters (?r - robot ?w - wrench ?b - bolt ?c - contraption)
    :precondition (and)
    :effect (and))

  (:action fasten-screw
    :parameters (?r - robot ?sd - screwdriver ?s - screw ?c - contraption)
    :precondition (and)
    :effect (and))

  (:action fasten-nail
    :parameters (?r - robot ?h - hammer ?n - nail ?c - contraption)
    :precondition (and)
    :effect (and))
)
