# Scenario 5 of Cao et al. (2023), Sec. 6: as Scenario 4 plus a rectangular obstacle in
# the upper-right corner (non-convex free space).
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
#   - obstacle_strategy: paper (Algorithm 1 as listed, the paper's own). Measured
#     (report, "Non-convex scenarios"): the largest hidden part of any cell stays
#     below 0.1 % of it and Algorithm 1 never substitutes, so
#     visibility on or off, `paper`, `paper-body` or `project` give the same
#     run. The paper prints no obstacle coordinates; with r_c = 2 the cells are
#     limited to 0.8 round each robot and stay on the robots' side of the obstacle;
#     layouts tried for this file (grid 0.01, r_c = 2): a free-standing block
#     [3.7, 3.7, 4.4, 4.4] (hidden share 2.6 %, 234 iterations), an L of two
#     0.15-thick arms round the corner (20-46 %, `paper` stuck at its corners:
#     869 iterations unconverged, 976 without visibility), a bar [3.0, 3.25, 4.6, 3.4] under the peak (25 %, 857
#     iterations, not converged): in none did Algorithm 1 ever
#     substitute, and each left Table 2's x1.5 band (98-219 for the paper's 146).
#     This file keeps the block in the corner for Table 2; paper-wall and
#     hole-detour are where cells reach round obstacles and Algorithm 1 fires;
#   - obstacle: the paper shows a block in the upper-right corner without
#     coordinates; this file uses the rectangle [3.8, 3.8, 5, 5];
#   - Gaussian density (Eq. 24): centre (3.5, 3.5), a = b = delta = 1 (the paper
#     prints no values; this project's choice, a peak in the upper right);
#   - communication range r_c = 2.0 (not stated in the paper); cells limited to
#     the provably safe default r_c/2 - r_i = 0.8, not the paper's 0.5 r_c = 1.0
#     (with 1.0 a pair's half-plane appears inside the range disc at once when it
#     comes within r_c, and the cells flicker: see README);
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
  visibility: true                              # invisible set S_i removed (paper Sec. 4.2)
grid:
  resolution: 0.005                             # 1000 x 1000 grid, as the paper's MATLAB area
controller:
  type: double_integrator                       # paper Eqs. 12-13
  kp: 1.0
  kd: 0.95
  dt: 0.25
  max_speed: 1.0
obstacle_strategy: paper
stop:
  tolerance: 5.0e-3                             # mean position error, = 1e-3 x region size 5
  max_iterations: 1000
