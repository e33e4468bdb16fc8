; Sort (example user domain), partial domain: what the method is given.
; Types, the goal predicate and every controller with typed parameters; no dynamic predicate and
; no precondition or effect (learning invents those from demonstrations).
(define (domain sort)
  (:requirements :strips :typing)
  (:types robot cube bin - object)
  (:predicates
    ; goal predicate (given with a classifier in sort_env.py)
    (in-bin ?c - cube ?b - bin))

  (:action pick
    :parameters (?r - robot ?c - cube)
    :precondition (and)
    :effect (and))

  (:action drop
    :parameters (?r - robot ?c - cube ?b - bin)
    :precondition (and)
    :effect (and)))
