; Test distribution: three toys, the robot holds a toy, the box is already near.
(define (problem table-clean-test-3toys-holding-toy)
  (:domain table-clean)
  (:objects robby - robot toy1 toy2 toy3 - toy box1 - box towel1 - towel table1 - table)
  (:init (holding-toy robby toy2) (on-table toy1 table1) (on-table toy3 table1)
         (towel-in-box towel1 box1) (near robby box1))
  (:goal (and (in-box toy1 box1) (in-box toy2 box1) (in-box toy3 box1) (clean table1) (towel-in-box towel1 box1))))
