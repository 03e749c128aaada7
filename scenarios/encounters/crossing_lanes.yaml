# The four-way crossing (crossing.yaml) with right-hand traffic: a move into the left half or
# the centre line of its street weighs half again as much (planning.keep_right), so each
# robot drives its street's right lane, 8 cells a leg instead of the centre line's 6, and the
# two robots of a street pass each other in opposite lanes instead of meeting head-on
# (encounter suite, issue 14). Same robots, tasks and priorities as the crossing.
name: encounter-crossing-lanes
duration: 120
coordination: priority
planning: {keep_right: 0.5}
workspace:
  rows: 7
  cols: 7
  cell: 1.0
  origin: R25
  blocked: [R1, R2, R8, R9, R6, R7, R13, R14, R36, R37, R43, R44, R41, R42, R48, R49]
robots:
  - {id: west,  start: R22, task: "[]<> R28 && []<> R22", priority: 0}
  - {id: east,  start: R28, task: "[]<> R22 && []<> R28", priority: 1}
  - {id: south, start: R4,  task: "[]<> R46 && []<> R4",  priority: 2}
  - {id: north, start: R46, task: "[]<> R4 && []<> R46",  priority: 3}
