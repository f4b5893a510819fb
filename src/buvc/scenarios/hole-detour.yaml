# Not in the paper: a region with a hole. Two robots start left of a 1 x 2 hole;
# the density peaks right behind it, so their centroids start out of straight
# reach and both must go round. Used to compare the obstacle strategies
# `paper` (Algorithm 1) and `project` (see README). Values are this project's.
name: hole-detour
description: "Hole: two robots must go round a rectangular hole to the density behind it"
domain:
  polygon: [[0, 0], [5, 0], [5, 5], [0, 5]]
  holes: [[[2, 1.5], [3, 1.5], [3, 3.5], [2, 3.5]]]
density:
  gaussian: {center: [4.2, 2.5], a: 2.0, b: 2.0, delta: 1.0}
robots:
  defaults: {radius: 0.2, uncertainty: 0.5}
  positions: [[0.8, 2.5], [0.8, 1.2]]
cells:
  kind: buvc
grid:
  resolution: 0.01
controller: {type: double_integrator, kp: 1.0, kd: 1.0, dt: 0.1, max_speed: 1.0}
obstacle_strategy: project
stop: {tolerance: 5.0e-3, max_iterations: 1500}
