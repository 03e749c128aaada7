# Thesis experiment 1.2 (section 6.3): the tasks of experiment 1, communication-free, with a
# person walking at random through the workspace. Rosie 0 starts in R13. The thesis saw 14
# conflicts in 120 s; while re-planning, linear and angular speeds are capped at 0.25.
name: exp1-commfree-human
namespace: fleet
duration: 120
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
  - {id: rosie0, start: R13, task: "[]<> R8 && []<> R20",  priority: 0}
  - {id: rosie1, start: R23, task: "[]<> R17 && []<> R21", priority: 1}
humans:
  - {id: human0, radius: 0.25, random_walk: {speed: 0.5, seed: 3, start: R5}}
local_mpc:
  v_max: 0.25
  w_max: 0.25
