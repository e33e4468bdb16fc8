; Test distribution: three toys, the robot already holds the towel, one toy already in the box.
(define (problem table-clean-test-3toys-holding-towel)
  (:domain table-clean)
  (:objects robby - robot toy1 toy2 toy3 - toy box1 - box towel1 - towel table1 - table)
  (:init (holding-towel robby towel1) (on-table toy1 table1) (on-table toy2 table1) (in-box toy3 box1))
  (:goal (and (in-box toy1 box1) (in-box toy2 box1) (in-box toy3 box1) (clean table1) (towel-in-box towel1 box1))))
