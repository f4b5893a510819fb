# Four TurtleBot3 Burgers on ROBOTIS's turtlebot3_world map (the hexagonal arena with
# nine pillars that labs run nav2 on), started where the simulator's spawn point is
# (-2.0, -0.5) and beside it; the room's settings otherwise (turtlebot-room.yaml).
name: turtlebot3-world
description: "four TurtleBot3s on ROBOTIS's turtlebot3_world nav2 map"
domain:
  map: map.yaml
robots:
  defaults: {radius: 0.15}
  list:
    - {position: [-2.0, -0.5], uncertainty: 0.8}
    - {position: [-2.0, 0.0], uncertainty: 0.7}
    - {position: [-1.5, -0.5], uncertainty: 0.6}
    - {position: [-1.5, 0.0], uncertainty: 0.3}
cells: {kind: buvc, visibility: true}
grid: {resolution: 0.01}
controller: {type: unicycle, k: 1.0, dt: 0.1, max_speed: 0.22, max_turn_rate: 2.84}
obstacle_strategy: project
stop: {tolerance: 5.0e-3, max_iterations: 1500}
