; sort, partial domain: what learning is given. Types, the goal and static predicates
; (each with a classifier in the environment) and every controller as an action with typed
; parameters; no dynamic predicate, no precondition, no effect: learning invents those.
(define (domain sort)
  (:requirements :strips :typing)
  (:types robot cube bin - object)
  (:predicates
    ; goal predicate (given, with a classifier)
    (in-bin ?c - cube ?b - bin))

  (:action pick
    :parameters (?r - robot ?c - cube)
    :precondition (and)
    :effect (and))

  (:action drop
    :parameters (?r - robot ?c - cube ?b - bin)
    :precondition (and)
    :effect (and)))
