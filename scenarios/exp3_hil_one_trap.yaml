# Variant of exp3_hil_one (thesis 6.5, experiment 3.1) with a trap region. The thesis'
# experiment 3 tasks have no "[] !Rx" part, so their Büchi automata have no trap states and
# the mixed-initiative law's trap term (kappa_t, thesis 5.3) never acts. Here Rosie 1 must
# also never enter R24 (3, 1), the region to the right of R23 that its scripted operator
# (teleop/exp3_rosie1.txt, the same script as in exp3_hil_one) drives into while exploring
# at 100-112 s. R24 is a trap region in every Büchi state, so the human's authority falls to
# 0 from 1 m before R24's boundary to 0.6 m before it (hil.d_s + hil.eps, hil.d_s; the
# default blend min(kappa_o, kappa_t)), while the robot's own regions R22 and R28 stay 1.5 m
# and 1.58 m from it, with full authority. Expected: 0 collisions, 0 violations (R24 never
# entered), both goals still visited. Everything else is exp3_hil_one's.
name: exp3-hil-one-trap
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
  - {id: rosie1, start: R22, task: "[]<> R22 && []<> R28 && [] !R24", priority: 1}
  - {id: rosie2, start: R10, task: "[]<> R10 && []<> R11", priority: 2}
humans:
  - {id: human0, radius: 0.25, random_walk: {speed: 0.4, seed: 7, start: R30}}
hil:
  v_max: 0.5
  w_max: 0.8
teleop:
  - {robot: rosie1, script: teleop/exp3_rosie1.txt}
