; Blocks (side view under gravity), oracle domain.
; Used only to generate demonstrations and to evaluate; learning never reads this file.
; Goals are two-level towers: (on ?top ?bottom) pairs. A block is clear when no block is on it
; (a derived predicate: forall / not).
(define (domain blocks)
  (:requirements :strips :typing :equality :negative-preconditions :universal-preconditions
                 :derived-predicates)
  (:types robot block - object)
  (:predicates
    ; goal predicate (given to the method with a classifier)
    (on ?a - block ?b - block)
    ; basic dynamic predicates (to be invented)
    (ontable ?b - block)
    (holding ?r - robot ?b - block)
    (hand-empty ?r - robot)
    ; derived
    (clear ?b - block))

  (:derived (clear ?b - block)
    (forall (?o - block) (not (on ?o ?b))))

  (:action pick-from-table
    :parameters (?r - robot ?b - block)
    :precondition (and (hand-empty ?r) (ontable ?b) (clear ?b))
    :effect (and (holding ?r ?b) (not (hand-empty ?r)) (not (ontable ?b))))

  (:action unstack
    :parameters (?r - robot ?b - block ?c - block)
    :precondition (and (hand-empty ?r) (on ?b ?c) (clear ?b))
    :effect (and (holding ?r ?b) (not (hand-empty ?r)) (not (on ?b ?c))))

  (:action stack
    :parameters (?r - robot ?b - block ?c - block)
    :precondition (and (holding ?r ?b) (clear ?c) (not (= ?b ?c)))
    :effect (and (on ?b ?c) (hand-empty ?r) (not (holding ?r ?b))))

  (:action put-on-table
    :parameters (?r - robot ?b - block)
    :precondition (holding ?r ?b)
    :effect (and (ontable ?b) (hand-empty ?r) (not (holding ?r ?b)))))
