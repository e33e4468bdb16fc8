; blocks test task sampled by envs2d (test-7blocks, seed [100, 0]): the oracle abstraction of its initial state.
(define (problem blocks-test-0)
  (:domain blocks)
  (:objects robby - robot b0 b1 b2 b3 b4 b5 b6 - block)
  (:init
    (hand-empty robby)
    (on b3 b4)
    (ontable b0)
    (ontable b1)
    (ontable b2)
    (ontable b4)
    (ontable b5)
    (ontable b6))
  (:goal (and (on b1 b2) (on b0 b4) (on b5 b3))))
