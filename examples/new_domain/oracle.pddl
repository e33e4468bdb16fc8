; Sort (example user domain), oracle domain: only for generating demonstrations and evaluating.
; A cube is picked from the table and dropped over a bin; physics decides whether it lands inside.
(define (domain sort)
  (:requirements :strips :typing)
  (:types robot cube bin - object)
  (:predicates
    (in-bin ?c - cube ?b - bin)
    (hand-empty ?r - robot)
    (holding ?r - robot ?c - cube)
    (on-table ?c - cube))

  (:action pick
    :parameters (?r - robot ?c - cube)
    :precondition (and (hand-empty ?r) (on-table ?c))
    :effect (and (holding ?r ?c) (not (hand-empty ?r)) (not (on-table ?c))))

  (:action drop
    :parameters (?r - robot ?c - cube ?b - bin)
    :precondition (holding ?r ?c)
    :effect (and (in-bin ?c ?b) (hand-empty ?r) (not (holding ?r ?c)))))
