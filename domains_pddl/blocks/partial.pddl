; Blocks, partial domain: exactly what the method is given.
; Types, the goal predicate (classifier in envs2d.blocks), every controller as an action with its
; typed parameters and an empty precondition and effect. No dynamic predicate.
(define (domain blocks)
  (:requirements :strips :typing)
  (:types robot block - object)
  (:predicates
    ; goal predicate
    (on ?a - block ?b - block))

  (:action pick-from-table
    :parameters (?r - robot ?b - block)
    :precondition (and)
    :effect (and))

  (:action unstack
    :parameters (?r - robot ?b - block ?c - block)
    :precondition (and)
    :effect (and))

  (:action stack
    :parameters (?r - robot ?b - block ?c - block)
    :precondition (and)
    :effect (and))

  (:action put-on-table
    :parameters (?r - robot ?b - block)
    :precondition (and)
    :effect (and)))
