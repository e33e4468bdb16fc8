; satellites test task sampled by envs2d (test-3sat-3tgt, seed [100, 0]): the oracle abstraction of its initial state.
(define (problem satellites-test-0)
  (:domain satellites)
  (:objects sat0 sat1 sat2 - satellite tgt0 tgt1 tgt2 - target)
  (:init
    (calibration-target sat0 tgt1)
    (calibration-target sat1 tgt1)
    (calibration-target sat2 tgt1)
    (has-camera sat1)
    (has-geiger sat2)
    (has-infrared sat0)
    (shoots-chem-x sat1)
    (shoots-chem-x sat2))
  (:goal (and (camera-reading tgt0) (camera-reading tgt1) (geiger-reading tgt2))))
