; Packing, oracle domain. Used only to generate demonstrations and to evaluate; learning never reads it.
;
; Every item must end up packed. A box's divider splits it into a left and a right region, each
; holding at most one item: placing needs the region empty, a derived predicate (no item in it:
; forall / not). A region takes an item only when it is wide (visible in the image, not a feature);
; sliding the divider widens the narrow region, and is possible only while the box is empty.
(define (domain packing)
  (:requirements :strips :typing :negative-preconditions :universal-preconditions :derived-predicates)
  (:types robot box item - object)
  (:predicates
    ; goal predicate (given with a classifier)
    (packed ?i - item)
    ; basic dynamic predicates (to be invented)
    (hand-empty ?r - robot)
    (holding ?r - robot ?i - item)
    (on-table ?i - item)
    (in-left ?i - item ?b - box)
    (in-right ?i - item ?b - box)
    (left-wide ?b - box)
    (right-wide ?b - box)
    ; derived predicates
    (left-empty ?b - box)
    (right-empty ?b - box))

  (:derived (left-empty ?b - box)
    (forall (?i - item) (not (in-left ?i ?b))))

  (:derived (right-empty ?b - box)
    (forall (?i - item) (not (in-right ?i ?b))))

  (:action pick
    :parameters (?r - robot ?i - item)
    :precondition (and (hand-empty ?r) (on-table ?i))
    :effect (and (holding ?r ?i) (not (hand-empty ?r)) (not (on-table ?i))))

  (:action place-left
    :parameters (?r - robot ?i - item ?b - box)
    :precondition (and (holding ?r ?i) (left-wide ?b) (left-empty ?b))
    :effect (and (in-left ?i ?b) (packed ?i) (hand-empty ?r) (not (holding ?r ?i))))

  (:action place-right
    :parameters (?r - robot ?i - item ?b - box)
    :precondition (and (holding ?r ?i) (right-wide ?b) (right-empty ?b))
    :effect (and (in-right ?i ?b) (packed ?i) (hand-empty ?r) (not (holding ?r ?i))))

  ; sliding the divider widens one region and leaves the other wide (a box is at least 3.2 wide,
  ; so at most one region is narrow); it moves only while the box is empty
  (:action widen-left
    :parameters (?r - robot ?b - box)
    :precondition (and (hand-empty ?r) (left-empty ?b) (right-empty ?b) (not (left-wide ?b)))
    :effect (left-wide ?b))

  (:action widen-right
    :parameters (?r - robot ?b - box)
    :precondition (and (hand-empty ?r) (left-empty ?b) (right-empty ?b) (not (right-wide ?b)))
    :effect (right-wide ?b)))
