# Thesis experiment 1.1 (section 6.3, Table 6.1): two Rosies survey two regions each,
# coordinating by priority with local communication. Expected: no collision, both tasks
# satisfied; the thesis saw 4 conflicts in 140 s.
name: exp1-local-communication
namespace: fleet
duration: 140                 # s of (simulated) time
coordination: priority
planning: {ties: lowest}      # of equally short routes the thesis planner's (Tables 6.1-6.2)
sim: {slip: 0.05}             # the thesis' Rosies slip on their omni wheels (see sim/world.py)
workspace:
  rows: 5
  cols: 6
  cell: 1.0                   # m; regions R1..R30, row-major from the bottom-left
  origin: R15                 # world origin at this region's centre (thesis 6.2)
  blocked: []
  labels: {}
defaults:                     # thesis 6.3
  v_max: 0.35
  w_max: 0.35
  sensing_radius: 0.8
  safe_distance: 0.6
  radius: 0.275
  footprint: 0.64
robots:
  - {id: rosie0, start: R7,  task: "[]<> R8 && []<> R20",  priority: 0}
  - {id: rosie1, start: R23, task: "[]<> R17 && []<> R21", priority: 1}
