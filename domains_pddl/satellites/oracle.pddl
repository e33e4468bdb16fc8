; Satellites (SE2), oracle domain.
; Used only to generate demonstrations and to evaluate; learning never reads this file.
; A satellite sees at most one target at a time: move-to deletes every other sees atom of the
; satellite (deletes apply before adds, so (sees ?s ?t) ends up true).
(define (domain satellites)
  (:requirements :strips :typing :negative-preconditions :conditional-effects)
  (:types satellite target - object)
  (:predicates
    ; goal predicates (given to the method with classifiers)
    (camera-reading ?t - target)
    (infrared-reading ?t - target)
    (geiger-reading ?t - target)
    ; static predicates (given with classifiers)
    (has-camera ?s - satellite)
    (has-infrared ?s - satellite)
    (has-geiger ?s - satellite)
    (shoots-chem-x ?s - satellite)
    (shoots-chem-y ?s - satellite)
    (calibration-target ?s - satellite ?t - target)
    ; basic dynamic predicates (to be invented)
    (sees ?s - satellite ?t - target)
    (calibrated ?s - satellite)
    (has-chem-x ?t - target)
    (has-chem-y ?t - target))

  (:action move-to
    :parameters (?s - satellite ?t - target)
    :precondition (not (sees ?s ?t))
    :effect (and (forall (?o - target) (not (sees ?s ?o))) (sees ?s ?t)))

  (:action calibrate
    :parameters (?s - satellite ?t - target)
    :precondition (and (sees ?s ?t) (calibration-target ?s ?t))
    :effect (calibrated ?s))

  (:action shoot-chem-x
    :parameters (?s - satellite ?t - target)
    :precondition (and (sees ?s ?t) (shoots-chem-x ?s))
    :effect (has-chem-x ?t))

  (:action shoot-chem-y
    :parameters (?s - satellite ?t - target)
    :precondition (and (sees ?s ?t) (shoots-chem-y ?s))
    :effect (has-chem-y ?t))

  (:action take-camera-reading
    :parameters (?s - satellite ?t - target)
    :precondition (and (sees ?s ?t) (has-camera ?s) (calibrated ?s) (has-chem-x ?t))
    :effect (camera-reading ?t))

  (:action take-infrared-reading
    :parameters (?s - satellite ?t - target)
    :precondition (and (sees ?s ?t) (has-infrared ?s) (calibrated ?s) (has-chem-y ?t))
    :effect (infrared-reading ?t))

  (:action take-geiger-reading
    :parameters (?s - satellite ?t - target)
    :precondition (and (sees ?s ?t) (has-geiger ?s) (calibrated ?s))
    :effect (geiger-reading ?t)))
