# Thesis experiment 2.2 (section 6.4): the setting of experiment 2, communication-free. R20 is
# a trap region for every robot, which shows the trade-off of the local MPC's obstacle and
# trap-state terms (Eq. 5.1, P_o > P_ot).
name: exp2-commfree
namespace: fleet
duration: 185
coordination: comm_free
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
