# Not in the paper: Table 1's nine robots with a wall across the middle and the
# density's peak behind it, so that centroids really fall behind the obstacle
# (in the invisible set S_i of Sec. 4.2) and Algorithm 1's virtual centroid is
# used. paper-5 and paper-6 never need it: their centroids stay in straight reach.
#
# Values (this project's choice):
#   - wall: the rectangle [1.0, 2.4, 4.0, 2.75]; Table 1's robots 7 and 8 start
#     0.25 from it, robot 4 0.4 below it;
#   - density: Gaussian (Eq. 24) centred (2.5, 3.8) behind the wall, a = b = delta = 1;
#   - cells: BUVC of Sec. 4.1 (cell = convex cell minus the obstacle, hidden points
#     kept, so that a centroid can be hidden), all-to-all communication;
#   - obstacle_strategy: paper (Algorithm 1), step delta = 5 % of the region (0.25);
#   - controller and stop: as paper-1..6 (double integrator, K_p = 1, K_d = 0.95,
#     dt = 0.25, speed <= 1; mean target error below 5e-3).
name: paper-wall
description: "Table 1's robots, a wall across the middle, the density behind it: centroids fall behind the wall"
domain:
  rectangle: [0.0, 0.0, 5.0, 5.0]
obstacles:
  - rectangle: [1.0, 2.4, 4.0, 2.75]
density:
  gaussian: {center: [2.5, 3.8], a: 1.0, b: 1.0, delta: 1.0}
robots:
  defaults: {radius: 0.2, uncertainty: 0.5}
  positions:
    - [0.4, 1.0]
    - [1.0, 0.5]
    - [2.0, 1.0]
    - [2.5, 2.0]
    - [3.0, 0.5]
    - [1.0, 4.0]
    - [1.0, 3.0]
    - [3.7, 3.0]
    - [3.0, 4.0]
cells:
  kind: buvc
  visibility: false
grid:
  resolution: 0.005
controller:
  type: double_integrator
  kp: 1.0
  kd: 0.95
  dt: 0.25
  max_speed: 1.0
obstacle_strategy: paper
stop:
  tolerance: 5.0e-3
  max_iterations: 1000
