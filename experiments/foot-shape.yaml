name: foot-shape
description: "A-foot: cylinder feet lying across the body (radius 0.03 m) of half-width 0.03-0.20 m (default 0.08), and sphere feet (included: foot-shape-sphere); three controllers, flat and uneven (0.20 m), 10 seeds of the nominal randomized conditions (the headline claims are also evaluated per foot width on these runs)"
include: [foot-shape-sphere]
base:
  duration: 20.0
  randomize: nominal
  robot: {foot: {shape: cylinder, radius: 0.03}}
sweep:
  robot.foot.half_width: [0.03, 0.05, 0.08, 0.12, 0.20]
  controller.name: [proposed, trajectory, vmc_fixed_swing]
  terrain: [flat, uneven]
  seed: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
