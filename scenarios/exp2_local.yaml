# Thesis experiment 2.1 (section 6.4, Table 6.2): three Rosies, R20 forbidden to all,
# priority hierarchy rosie0 > rosie1 > rosie2. The thesis saw 9 conflicts in 185 s.
name: exp2-local-communication
namespace: fleet
duration: 185
coordination: priority
planning: {ties: lowest}      # of equally short routes the thesis planner's (Tables 6.1-6.2)
sim: {slip: 0.05}             # the thesis' Rosies slip on their omni wheels (see sim/world.py)
workspace:
  rows: 5
  cols: 6
  cell: 1.0
  origin: R15
  blocked: []
  labels: {}
robots:
  - {id: rosie0, start: R21, task: "([]<> R14 || []<> R15) && [] !R20", priority: 0}
  - {id: rosie1, start: R13, task: "[]<> R26 && [] !R20", priority: 1}
  - {id: rosie2, start: R17, task: "[]<> R11 && []<> R27 && [] !R20", priority: 2}
