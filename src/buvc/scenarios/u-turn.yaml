# Not in the paper: an edge dent. A U-shaped room (a notch comes in from the top
# edge, x in [2, 3], y above 1.5); what matters is in the right arm. The lower
# robot must go round the notch's end; the upper one, boxed in its arm, can
# only press against the notch wall. Used to compare the obstacle strategies
# `paper` (Algorithm 1) and `project` (see README). Values are this project's.
name: u-turn
description: "Edge dent: two robots in the left arm of a U-shaped room, density in the right arm"
domain:
  polygon: [[0, 0], [5, 0], [5, 5], [3, 5], [3, 1.5], [2, 1.5], [2, 5], [0, 5]]
density:
  gaussian: {center: [4.0, 4.0], a: 2.0, b: 2.0, delta: 1.0}
robots:
  defaults: {radius: 0.2, uncertainty: 0.5}
  positions: [[1.0, 4.0], [1.0, 0.8]]
cells:
  kind: buvc
grid:
  resolution: 0.01
controller: {type: double_integrator, kp: 1.0, kd: 1.0, dt: 0.1, max_speed: 1.0}
obstacle_strategy: project
stop: {tolerance: 5.0e-3, max_iterations: 1500}
