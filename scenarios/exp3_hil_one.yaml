# Thesis experiment 3.1 (section 6.5, Table 6.3): three Rosies, communication-free; a person
# walks in the workspace and drives Rosie 1 with a joystick (human limits 0.5 m/s, 0.8 rad/s).
# The thesis saw 13 conflicts.
name: exp3-hil-one
namespace: fleet
duration: 180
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
  - {id: rosie1, start: R22, task: "[]<> R22 && []<> R28", priority: 1}
  - {id: rosie2, start: R10, task: "[]<> R10 && []<> R11", priority: 2}
humans:
  - {id: human0, radius: 0.25, random_walk: {speed: 0.4, seed: 7, start: R30}}
hil:
  v_max: 0.5
  w_max: 0.8
teleop:                       # scripted operator (thesis 6.5): spin 180 degrees at 60 s, into
  - {robot: rosie1, script: teleop/exp3_rosie1.txt}   # rosie0, explore 100-145 s, at the
                                                      # person, into rosie2
