# Thesis experiment 3.2 (section 6.5): Rosie 0 and Rosie 1 each driven by an operator, no
# person in the workspace, communication-free. The thesis does not list the start regions of
# 3.2 ("the starting regions differ from the last example"); these are ours.
name: exp3-hil-two
namespace: fleet
duration: 150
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
  - {id: rosie0, start: R7,  task: "[]<> R8 && []<> R20",  priority: 0}
  - {id: rosie1, start: R29, task: "[]<> R22 && []<> R28", priority: 1}
  - {id: rosie2, start: R11, task: "[]<> R10 && []<> R11", priority: 2}
hil:
  v_max: 0.5
  w_max: 0.8
teleop:                       # scripted operators (thesis 6.5): from ~30 s both drive at the
  - {robot: rosie0, script: teleop/exp3_two_rosie0.txt}   # other robots (once head-on),
  - {robot: rosie1, script: teleop/exp3_two_rosie1.txt}   # explore and spin 180 degrees
