# The paper's TurtleBot3 experiment (Cao et al. 2023, Sec. 7.3) on an occupancy-grid
# map, as the real robots would run it: the environment comes from a nav2 map
# (maps/paper-room.yaml + .pgm, 0.05 m cells), not from shapes.
#
# The map was made by this project (buvc.config.maps.paper_room, written with
# buvc.config.maps.write_map in nav2 map_saver's format): the 5 m x 5 m room with its
# 1 m box in the middle ([2, 3] x [2, 3]), 0.1 m occupied walls, unknown space
# outside the walls and inside the box, as a SLAM map shows them. The free cells
# holding the robots are the region; the box is an obstacle.
#
# Everything else is turtlebot-buvc-obstacle's (see that file for the choices the
# paper leaves open), except the grid: 0.01 m instead of 0.005 m, so that a run
# (and `buvc ros` on simulated robots) takes seconds.
name: turtlebot-room
description: "TurtleBot3 experiment 7.3 on a nav2 occupancy map of the 5 m room with its 1 m box"
domain:
  map: maps/paper-room.yaml                     # relative to this file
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
  visibility: true                              # invisible set S_i removed (paper Sec. 4.2)
grid:
  resolution: 0.01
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
