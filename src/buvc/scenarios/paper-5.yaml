# Scenario 5 of Cao et al. (2023), Sec. 6: as Scenario 4 plus a rectangular obstacle in
# the upper-right corner (non-convex free space).
#
# Values the paper leaves open, and what this file chooses:
#   - units: the paper's 1000 x 1000 MATLAB area is mapped to a 5 x 5 region, so
#     that Table 1's coordinates (all in [0, 5]) fit; grid resolution 0.005 keeps
#     the 1000 x 1000 discretisation;
#   - controller: double integrator (Eqs. 12-13) with K_p = K_d = 1, dt = 0.1,
#     speed limited to 1.0 (the paper gives no gains, step or limit);
#   - stop: mean position error below 5e-3 (1e-3 of the region size), at most
#     1000 iterations (the paper reports 119-267 iterations to "stable"; the
#     limited range slows it: about 400-750 iterations with K_p = K_d = 1);
#   - obstacle_strategy: project (the library's safe default; `paper` is Algorithm 1);
#   - obstacle: the paper shows a block in the upper-right corner without
#     coordinates; this file uses the rectangle [3.8, 3.8, 5, 5];
#   - Gaussian density (Eq. 24): centre (3.5, 3.5), a = b = delta = 1 (the paper
#     prints no values; this project's choice, a peak in the upper right);
#   - communication range r_c = 2.0 (not stated in the paper) and, as the paper
#     says, cells limited to 0.5 r_c = 1.0 (the provably safe default would be
#     r_c/2 - r = 0.8);
#   - note: all lambda_i are equal (Table 1), so these BUVCs coincide with
#     buffered Voronoi cells; the buffer between two robots is r_i + r_j = 0.4 wide.

name: paper-5
description: "Paper Scenario 5: as paper-4 plus a corner obstacle [3.8, 3.8, 5, 5]"
domain:
  rectangle: [0.0, 0.0, 5.0, 5.0]
obstacles:
  - rectangle: [3.8, 3.8, 5.0, 5.0]             # upper-right corner block (paper Fig. 12)
density:
  gaussian: {center: [3.5, 3.5], a: 1.0, b: 1.0, delta: 1.0}   # paper Eq. 24
robots:
  defaults: {radius: 0.2, uncertainty: 0.5}     # Table 1: r_i = 0.2, lambda_i = 0.5 for all nine
  positions:                                    # Table 1, p(k = 0)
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
  communication_range: 2.0
  cell_range: 1.0                               # 0.5 x communication range, as the paper
  visibility: true                              # invisible set S_i removed (paper Sec. 4.2)
grid:
  resolution: 0.005                             # 1000 x 1000 grid, as the paper's MATLAB area
controller:
  type: double_integrator                       # paper Eqs. 12-13
  kp: 1.0
  kd: 1.0
  dt: 0.1
  max_speed: 1.0
obstacle_strategy: project
stop:
  tolerance: 5.0e-3                             # mean position error, = 1e-3 x region size 5
  max_iterations: 1000
