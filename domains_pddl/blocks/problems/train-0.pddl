; blocks train task sampled by envs2d (train-5blocks, seed [100, 0]): the oracle abstraction of its initial state.
(define (problem blocks-train-0)
  (:domain blocks)
  (:objects robby - robot b0 b1 b2 b3 b4 - block)
  (:init
    (hand-empty robby)
    (on b1 b2)
    (ontable b0)
    (ontable b2)
    (ontable b3)
    (ontable b4))
  (:goal (and (on b3 b1) (on b4 b2))))
