# Not in the paper: Table 1's nine robots with a short wall (a plate) across the
# middle and the density's peak behind it, so that centroids really fall behind the
# obstacle (in the invisible set S_i of Sec. 4.2) and Algorithm 1's virtual centroid
# is used as the paper's listing gives it: only for a robot within r_i + delta of
# the wall whose centroid is hidden behind it (the segment p_i c_i crosses the wall).
# paper-5 and paper-6 never need it (see their files).
#
# Values (this project's choice):
#   - wall: the plate [2.0, 2.4, 3.0, 2.5]; Table 1's robot 4 (2.5, 2.0) starts 0.4
#     below it. Its cell of Sec. 4.1 reaches round both ends of the plate and holds
#     the density behind it, so its centroid lies behind the plate: the robot walks
#     along the plate (lines 9-10) until it sees its centroid. A longer wall
#     ([1.0, 2.4, 4.0, 2.75], this file's earlier layout) leaves robots under its
#     corners with centroids they see but cannot reach (closer than r_i to the
#     wall), which the paper's test does not substitute: that run stalls (the
#     report's non-convex table shows `paper-body` converging there);
#   - density: Gaussian (Eq. 24) centred (2.5, 3.8) behind the wall, a = b = delta = 1;
#   - cells: BUVC of Sec. 4.1 (cell = convex cell minus the obstacle, hidden points
#     kept, so that a centroid can be hidden), all-to-all communication. With
#     visibility on, each cell is what its robot sees and no centroid is hidden;
#   - obstacle_strategy: paper (Algorithm 1), step delta = 5 % of the region (0.25);
#   - controller and stop: as paper-1..6 (double integrator, K_p = 1, K_d = 0.95,
#     dt = 0.25, speed <= 1; mean target error below 5e-3).
name: paper-wall
description: "Table 1's robots, a plate across the middle, the density behind it: centroids fall behind the plate"
domain:
  rectangle: [0.0, 0.0, 5.0, 5.0]
obstacles:
  - rectangle: [2.0, 2.4, 3.0, 2.5]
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
