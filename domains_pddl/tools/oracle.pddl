; Tools, oracle domain. Used only to generate demonstrations and to evaluate; learning never reads it.
;
; The hand holds one object at a time. An item is picked from the table, placed (seated) on a
; contraption, then fastened there with the matching tool held: wrench-bolt, hammer-nail, and a
; screwdriver whose tip fits the screw head (static `fits`). A seated item cannot be picked up
; again: pick needs the item loose, a derived predicate (no contraption holds it: forall / not).
(define (domain tools)
  (:requirements :strips :typing :negative-preconditions :universal-preconditions :derived-predicates)
  (:types robot bolt screw nail wrench screwdriver hammer contraption - object)
  (:predicates
    ; static predicate (given, classifier reads only the point sets)
    (fits ?sd - screwdriver ?s - screw)
    ; goal predicates (given with classifiers)
    (bolt-fastened ?b - bolt ?c - contraption)
    (screw-fastened ?s - screw ?c - contraption)
    (nail-fastened ?n - nail ?c - contraption)
    ; basic dynamic predicates (to be invented)
    (hand-empty ?r - robot)
    (holding-bolt ?r - robot ?b - bolt)
    (holding-screw ?r - robot ?s - screw)
    (holding-nail ?r - robot ?n - nail)
    (holding-wrench ?r - robot ?w - wrench)
    (holding-screwdriver ?r - robot ?sd - screwdriver)
    (holding-hammer ?r - robot ?h - hammer)
    (bolt-placed ?b - bolt ?c - contraption)
    (screw-placed ?s - screw ?c - contraption)
    (nail-placed ?n - nail ?c - contraption)
    ; derived predicates
    (bolt-loose ?b - bolt)
    (screw-loose ?s - screw)
    (nail-loose ?n - nail)
  )

  (:derived (bolt-loose ?b - bolt)
    (forall (?c - contraption) (not (bolt-placed ?b ?c))))

  (:derived (screw-loose ?s - screw)
    (forall (?c - contraption) (not (screw-placed ?s ?c))))

  (:derived (nail-loose ?n - nail)
    (forall (?c - contraption) (not (nail-placed ?n ?c))))

  (:action pick-bolt
    :parameters (?r - robot ?b - bolt)
    :precondition (and (hand-empty ?r) (bolt-loose ?b))
    :effect (and (holding-bolt ?r ?b) (not (hand-empty ?r))))

  (:action pick-screw
    :parameters (?r - robot ?s - screw)
    :precondition (and (hand-empty ?r) (screw-loose ?s))
    :effect (and (holding-screw ?r ?s) (not (hand-empty ?r))))

  (:action pick-nail
    :parameters (?r - robot ?n - nail)
    :precondition (and (hand-empty ?r) (nail-loose ?n))
    :effect (and (holding-nail ?r ?n) (not (hand-empty ?r))))

  (:action pick-wrench
    :parameters (?r - robot ?w - wrench)
    :precondition (hand-empty ?r)
    :effect (and (holding-wrench ?r ?w) (not (hand-empty ?r))))

  (:action pick-screwdriver
    :parameters (?r - robot ?sd - screwdriver)
    :precondition (hand-empty ?r)
    :effect (and (holding-screwdriver ?r ?sd) (not (hand-empty ?r))))

  (:action pick-hammer
    :parameters (?r - robot ?h - hammer)
    :precondition (hand-empty ?r)
    :effect (and (holding-hammer ?r ?h) (not (hand-empty ?r))))

  (:action place-bolt
    :parameters (?r - robot ?b - bolt ?c - contraption)
    :precondition (holding-bolt ?r ?b)
    :effect (and (bolt-placed ?b ?c) (hand-empty ?r) (not (holding-bolt ?r ?b))))

  (:action place-screw
    :parameters (?r - robot ?s - screw ?c - contraption)
    :precondition (holding-screw ?r ?s)
    :effect (and (screw-placed ?s ?c) (hand-empty ?r) (not (holding-screw ?r ?s))))

  (:action place-nail
    :parameters (?r - robot ?n - nail ?c - contraption)
    :precondition (holding-nail ?r ?n)
    :effect (and (nail-placed ?n ?c) (hand-empty ?r) (not (holding-nail ?r ?n))))

  (:action put-down-wrench
    :parameters (?r - robot ?w - wrench)
    :precondition (holding-wrench ?r ?w)
    :effect (and (hand-empty ?r) (not (holding-wrench ?r ?w))))

  (:action put-down-screwdriver
    :parameters (?r - robot ?sd - screwdriver)
    :precondition (holding-screwdriver ?r ?sd)
    :effect (and (hand-empty ?r) (not (holding-screwdriver ?r ?sd))))

  (:action put-down-hammer
    :parameters (?r - robot ?h - hammer)
    :precondition (holding-hammer ?r ?h)
    :effect (and (hand-empty ?r) (not (holding-hammer ?r ?h))))

  (:action fasten-bolt
    :parameters (?r - robot ?w - wrench ?b - bolt ?c - contraption)
    :precondition (and (holding-wrench ?r ?w) (bolt-placed ?b ?c))
    :effect (bolt-fastened ?b ?c))

  (:action fasten-screw
    :parameters (?r - robot ?sd - screwdriver ?s - screw ?c - contraption)
    :precondition (and (holding-screwdriver ?r ?sd) (screw-placed ?s ?c) (fits ?sd ?s))
    :effect (screw-fastened ?s ?c))

  (:action fasten-nail
    :parameters (?r - robot ?h - hammer ?n - nail ?c - contraption)
    :precondition (and (holding-hammer ?r ?h) (nail-placed ?n ?c))
    :effect (nail-fastened ?n ?c))
)
