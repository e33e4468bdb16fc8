; satellites train task sampled by envs2d (train-2sat-2tgt, seed [100, 1]): the oracle abstraction of its initial state.
(define (problem satellites-train-1)
  (:domain satellites)
  (:objects sat0 sat1 - satellite tgt0 tgt1 - target)
  (:init
    (calibration-target sat0 tgt1)
    (calibration-target sat1 tgt0)
    (has-camera sat0)
    (has-camera sat1)
    (shoots-chem-x sat0))
  (:goal (and (camera-reading tgt0) (camera-reading tgt1))))
