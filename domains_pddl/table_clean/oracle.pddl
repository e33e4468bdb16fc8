; Table Clean (the UniPred paper's running example), oracle domain.
; Used only to generate demonstrations and to evaluate; learning never reads this file.
;
; Goal: every toy in the box, the table wiped clean and the towel stored back in the box. Constraints:
;  - wiping while a toy is on the table would sweep it away: WipeTable needs (table-clear ?tab),
;    a derived predicate that holds when no toy is on the table (forall / not);
;  - wiping is blocked while the box is on the near side: WipeTable needs (box-away ?r), derived
;    from "no box is near the robot";
;  - the towel can be taken from / put into the box only when the box is near.
(define (domain table-clean)
  (:requirements :strips :typing :negative-preconditions :universal-preconditions :derived-predicates)
  (:types robot toy box towel table - object)
  (:predicates
    ; goal predicates (given to the method with classifiers)
    (in-box ?t - toy ?b - box)
    (clean ?tab - table)
    (towel-in-box ?w - towel ?b - box)
    ; basic dynamic predicates (to be invented)
    (on-table ?t - toy ?tab - table)
    (holding-toy ?r - robot ?t - toy)
    (holding-towel ?r - robot ?w - towel)
    (hand-empty ?r - robot)
    (near ?r - robot ?b - box)
    ; derived predicates
    (table-clear ?tab - table)
    (box-away ?r - robot))

  (:derived (table-clear ?tab - table)
    (forall (?t - toy) (not (on-table ?t ?tab))))

  (:derived (box-away ?r - robot)
    (forall (?b - box) (not (near ?r ?b))))

  (:action pick-toy-from-table
    :parameters (?r - robot ?t - toy ?tab - table)
    :precondition (and (hand-empty ?r) (on-table ?t ?tab))
    :effect (and (holding-toy ?r ?t) (not (hand-empty ?r)) (not (on-table ?t ?tab))))

  (:action place-toy-in-box
    :parameters (?r - robot ?t - toy ?b - box)
    :precondition (holding-toy ?r ?t)
    :effect (and (in-box ?t ?b) (hand-empty ?r) (not (holding-toy ?r ?t))))

  (:action pull-box
    :parameters (?r - robot ?b - box)
    :precondition (not (near ?r ?b))
    :effect (near ?r ?b))

  (:action push-box
    :parameters (?r - robot ?b - box)
    :precondition (near ?r ?b)
    :effect (not (near ?r ?b)))

  (:action pick-towel-from-box
    :parameters (?r - robot ?w - towel ?b - box)
    :precondition (and (hand-empty ?r) (towel-in-box ?w ?b) (near ?r ?b))
    :effect (and (holding-towel ?r ?w) (not (hand-empty ?r)) (not (towel-in-box ?w ?b))))

  (:action place-towel-in-box
    :parameters (?r - robot ?w - towel ?b - box)
    :precondition (and (holding-towel ?r ?w) (near ?r ?b))
    :effect (and (towel-in-box ?w ?b) (hand-empty ?r) (not (holding-towel ?r ?w))))

  (:action wipe-table
    :parameters (?r - robot ?w - towel ?tab - table)
    :precondition (and (holding-towel ?r ?w) (table-clear ?tab) (box-away ?r))
    :effect (clean ?tab)))
