# TurtleBot3 experiment of Cao et al. (2023), Sec. 7.2: BUVC, four robots in a 5 m x 5 m
# room without obstacles.
#
# Values the paper leaves open, and what this file chooses:
#   - start positions: the paper only says "the top left corner"; this file uses
#     a 2 x 2 group around (0.6, 4.4) with 0.5 m spacing (gaps of 0.2 m between
#     bodies, 0.2 m from the walls);
#   - robot order: lambda = 0.8, 0.7, 0.6, 0.3 for robots 0..3 (paper's lambda_1..4);
#   - controller: a unicycle (TurtleBot3 is differential-drive). The paper says
#     1 m/s, but the TurtleBot3 Burger's limits are 0.22 m/s and 2.84 rad/s, which
#     this file uses; gain k = 1 (a unicycle reads no kp, kd), dt = 0.1 s;
#   - density: constant 1.0; cells unlimited (all-to-all: four robots in one room);
#   - stop: mean position error below 5e-3 m (1e-3 of the 5 m room), at most
#     1500 steps (150 s at dt = 0.1; the paper's BUVC run settles after 26 s);
#   - grid resolution 0.005 m (1000 x 1000, as the simulations);
#   - obstacle_strategy: project (the library's safe default).

name: turtlebot-buvc
description: "TurtleBot3 experiment 7.2: four robots, BUVC, obstacle-free 5 m room"
domain:
  rectangle: [0.0, 0.0, 5.0, 5.0]             # metres
density:
  constant: 1.0
robots:
  defaults: {radius: 0.15}                      # paper Sec. 7: r = 0.15 m
  list:
    - {position: [0.35, 4.65], uncertainty: 0.8}
    - {position: [0.85, 4.65], uncertainty: 0.7}
    - {position: [0.35, 4.15], uncertainty: 0.6}
    - {position: [0.85, 4.15], uncertainty: 0.3}
cells:
  kind: buvc
grid:
  resolution: 0.005
controller:
  type: unicycle
  k: 1.0
  dt: 0.1
  max_speed: 0.22                               # TurtleBot3 Burger, m/s
  max_turn_rate: 2.84                           # TurtleBot3 Burger, rad/s
obstacle_strategy: project
stop:
  tolerance: 5.0e-3
  max_iterations: 1500
