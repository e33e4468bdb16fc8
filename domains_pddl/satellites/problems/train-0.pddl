; satellites train task sampled by envs2d (train-2sat-2tgt, seed [100, 0]): the oracle abstraction of its initial state.
(define (problem satellites-train-0)
  (:domain satellites)
  (:objects sat0 sat1 - satellite tgt0 tgt1 - target)
  (:init
    (calibration-target sat0 tgt0)
    (calibration-target sat1 tgt0)
    (has-camera sat1)
    (has-geiger sat0)
    (shoots-chem-x sat0)
    (shoots-chem-x sat1))
  (:goal (and (camera-reading tgt0) (geiger-reading tgt1))))
