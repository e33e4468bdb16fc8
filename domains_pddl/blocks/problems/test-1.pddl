; blocks test task sampled by envs2d (test-6blocks, seed [100, 1]): the oracle abstraction of its initial state.
(define (problem blocks-test-1)
  (:domain blocks)
  (:objects robby - robot b0 b1 b2 b3 b4 b5 - block)
  (:init
    (hand-empty robby)
    (on b0 b3)
    (on b1 b5)
    (ontable b2)
    (ontable b3)
    (ontable b4)
    (ontable b5))
  (:goal (and (on b1 b0) (on b4 b2) (on b3 b5))))
