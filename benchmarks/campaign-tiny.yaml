# A CI-sized world for long Monte Carlo runs (buvc montecarlo, benchmarks/campaign.py):
# four robots of radius 0.15 in a 2 x 2 room, a 20 x 20 grid, Lloyd jumps of up to
# 0.3 per iteration, five iterations from each random start, and a uniform
# localisation error up to 0.15 (= the radius: lambda = 1, bound R_u = 0.15).
name: campaign-tiny
description: "Tiny room for many-trial safety campaigns"
domain:
  rectangle: [0.0, 0.0, 2.0, 2.0]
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
  max_iterations: 5
localization:
  model: uniform
  bound: 0.15
