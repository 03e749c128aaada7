# Two robots swap ends of a one-cell-wide corridor with a passing bay in the middle (R4):
# they meet head-on, the deadlock is detected, one robot yields into the bay and the other
# passes (issue 6, deadlocks). Set `coordination: comm_free` for the mocap-only variant.
name: corridor-swap
duration: 60
coordination: priority
workspace:
  rows: 3
  cols: 7
  cell: 1.0
  origin: R11
  blocked: [R1, R2, R3, R5, R6, R7, R15, R16, R17, R18, R19, R20, R21]
replan:
  deadlock_time: 5
robots:
  - {id: a, start: R8, task: "<> R14", priority: 0}
  - {id: b, start: R14, task: "<> R8", priority: 1}
