; Satellites, partial domain: exactly what the method is given.
; Types, the goal predicates (readings) and static predicates (instruments, chemicals,
; calibration targets) with classifiers in envs2d.satellites, and every controller as an action
; with its typed parameters and an empty precondition and effect. No dynamic predicate.
(define (domain satellites)
  (:requirements :strips :typing)
  (:types satellite target - object)
  (:predicates
    ; goal predicates
    (camera-reading ?t - target)
    (infrared-reading ?t - target)
    (geiger-reading ?t - target)
    ; static predicates
    (has-camera ?s - satellite)
    (has-infrared ?s - satellite)
    (has-geiger ?s - satellite)
    (shoots-chem-x ?s - satellite)
    (shoots-chem-y ?s - satellite)
    (calibration-target ?s - satellite ?t - target))

  (:action move-to
    :parameters (?s - satellite ?t - target)
    :precondition (and)
    :effect (and))

  (:action calibrate
    :parameters (?s - satellite ?t - target)
    :precondition (and)
    :effect (and))

  (:action shoot-chem-x
    :parameters (?s - satellite ?t - target)
    :precondition (and)
    :effect (and))

  (:action shoot-chem-y
    :parameters (?s - satellite ?t - target)
    :precondition (and)
    :effect (and))

  (:action take-camera-reading
    :parameters (?s - satellite ?t - target)
    :precondition (and)
    :effect (and))

  (:action take-infrared-reading
    :parameters (?s - satellite ?t - target)
    :precondition (and)
    :effect (and))

  (:action take-geiger-reading
    :parameters (?s - satellite ?t - target)
    :precondition (and)
    :effect (and)))
