; blocks train task sampled by envs2d (train-4blocks, seed [100, 1]): the oracle abstraction of its initial state.
(define (problem blocks-train-1)
  (:domain blocks)
  (:objects robby - robot b0 b1 b2 b3 - block)
  (:init
    (hand-empty robby)
    (on b3 b1)
    (ontable b0)
    (ontable b1)
    (ontable b2))
  (:goal (and (on b2 b3) (on b0 b1))))
