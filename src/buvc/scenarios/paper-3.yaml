# Scenario 3 of Cao et al. (2023), Sec. 6: BUVC with a limited communication range under
# a constant density.
#
# Values the paper leaves open, and what this file chooses:
#   - units: the paper's 1000 x 1000 MATLAB area is mapped to a 5 x 5 region, so
#     that Table 1's coordinates (all in [0, 5]) fit; grid resolution 0.005 keeps
#     the 1000 x 1000 discretisation;
#   - controller: double integrator (Eqs. 12-13) with K_p = K_d = 1, dt = 0.1,
#     speed limited to 1.0 (the paper gives no gains, step or limit);
#   - stop: mean position error below 5e-3 (1e-3 of the region size), at most
#     2000 iterations (the paper reports 119-267 iterations to "stable"; the limited range makes neighbour sets switch as distances cross r_c,
#     so this run settles slowly: about 1400 iterations with K_p = K_d = 1);
#   - obstacle_strategy: project (the library's safe default; `paper` is Algorithm 1);
#   - density: constant 1.0;
#   - communication range r_c = 2.0 (not stated in the paper) and, as the paper
#     says, cells limited to 0.5 r_c = 1.0 (the provably safe default would be
#     r_c/2 - r = 0.8);
#   - note: all lambda_i are equal (Table 1), so these BUVCs coincide with
#     buffered Voronoi cells; the buffer between two robots is r_i + r_j = 0.4 wide.

name: paper-3
description: "Paper Scenario 3: BUVC, communication range 2.0, cell range 1.0, constant density"
domain:
  rectangle: [0.0, 0.0, 5.0, 5.0]
density:
  constant: 1.0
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
  max_iterations: 2000
