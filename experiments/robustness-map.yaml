name: robustness-map
description: "Success (no fall in 20 s) over terrain z dimension 0.20-0.30 m x cylinder foot half-width 0.03-0.20 m, the three controllers, uneven terrain (50 m Webots patch), 3 seeds"
base:
  duration: 20.0
  terrain: uneven
  robot: {foot: {shape: cylinder, radius: 0.03}}
sweep:
  terrain.height: [0.20, 0.22, 0.24, 0.26, 0.28, 0.30]
  robot.foot.half_width: [0.03, 0.05, 0.08, 0.12, 0.20]
  controller.name: [proposed, trajectory, vmc_fixed_swing]
  seed: [0, 1, 2]
