name: foot-shape-sphere
description: "A-foot: point-like (sphere, radius 0.03 m) feet, the foot the paper's kinematics imply; the three controllers on flat and uneven (0.20 m) ground, 5 seeds of the nominal randomized conditions. Part of foot-shape."
base:
  duration: 20.0
  randomize: nominal
  robot: {foot: {shape: sphere, radius: 0.03}}
sweep:
  controller.name: [proposed, trajectory, vmc_fixed_swing]
  terrain: [flat, uneven]
  seed: [0, 1, 2, 3, 4]
