# Like campaign-tiny.yaml, but a density peak in the middle pulls the four robots
# together, so they press against each other's buffers: the world where plain BUVC
# cells let true discs overlap under localisation error (eight Lloyd iterations).
name: campaign-crowd
description: "Tiny room, central density peak: robots crowd each other"
domain:
  rectangle: [0.0, 0.0, 2.0, 2.0]
density:
  gaussian: {center: [1.0, 1.0], delta: 30}
robots:
  defaults: {radius: 0.15, uncertainty: 1.0}
  positions: [[0.5, 0.5], [1.0, 0.5], [0.5, 1.0], [1.0, 1.0]]
cells:
  kind: robust
grid:
  resolution: 0.1
controller:
  type: lloyd
  max_speed: 3.0
stop:
  max_iterations: 8
localization:
  model: uniform
  bound: 0.15
