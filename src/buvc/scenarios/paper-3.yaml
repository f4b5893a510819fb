# Scenario 3 of Cao et al. (2023), Sec. 6: BUVC with a limited communication range under
# a constant density.
#
# Values the paper leaves open, and what this file chooses:
#   - units: the paper's 1000 x 1000 MATLAB area is mapped to a 5 x 5 region, so
#     that Table 1's coordinates (all in [0, 5]) fit; grid resolution 0.005 keeps
#     the 1000 x 1000 discretisation;
#   - controller: double integrator (Eqs. 12-13) with K_p = 1, K_d = 0.95,
#     dt = 0.25, speed limited to 1.0 (the paper gives no gains, step or limit).
#     dt and K_d are chosen to match Table 2: a sweep over dt, K_d and the stop
#     rule (README, "Reproducing the paper") puts all six iteration counts within
#     x1.5 of the paper's; K_d = 0.95 centres paper-4 (the slowest in the paper)
#     and paper-6 in that band (K_d = 1 leaves paper-6 at its edge, 176 for 119);
#   - stop: mean distance to the pursued target below 5e-3 (1e-3 of the region
#     size) for 3 iterations while the cost has stopped falling (docs/method.md,
#     "Stop rule"), at most 1000 iterations (the paper: 119-267 to "stable");
#   - obstacle_strategy: project (the library's safe default; `paper` is Algorithm 1);
#   - density: constant 1.0;
#   - communication range r_c = 2.0 (not stated in the paper); cells limited to
#     the provably safe default r_c/2 - r_i = 0.8, not the paper's 0.5 r_c = 1.0
#     (with 1.0 a pair's half-plane appears inside the range disc at once when it
#     comes within r_c, and the cells flicker: see README);
#   - note: all lambda_i are equal (Table 1), so these BUVCs coincide with
#     buffered Voronoi cells; the buffer between two robots is r_i + r_j = 0.4 wide.

name: paper-3
description: "Paper Scenario 3: BUVC, communication range 2.0, cell range 0.8 (the safe r_c/2 - r_i), constant density"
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
grid:
  resolution: 0.005                             # 1000 x 1000 grid, as the paper's MATLAB area
controller:
  type: double_integrator                       # paper Eqs. 12-13
  kp: 1.0
  kd: 0.95
  dt: 0.25
  max_speed: 1.0
obstacle_strategy: project
stop:
  tolerance: 5.0e-3                             # mean position error, = 1e-3 x region size 5
  max_iterations: 1000
