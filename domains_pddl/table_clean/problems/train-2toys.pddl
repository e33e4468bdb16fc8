; Train distribution: two toys on the table, hand empty, towel in the (far) box.
(define (problem table-clean-train-2toys)
  (:domain table-clean)
  (:objects robby - robot toy1 toy2 - toy box1 - box towel1 - towel table1 - table)
  (:init (hand-empty robby) (on-table toy1 table1) (on-table toy2 table1) (towel-in-box towel1 box1))
  (:goal (and (in-box toy1 box1) (in-box toy2 box1) (clean table1) (towel-in-box towel1 box1))))
