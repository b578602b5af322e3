name: controller-comparison
description: "Fig. 6: the three controllers on flat ground and on uneven terrain (0.20 m), 5 seeds each"
base:
  duration: 20.0
sweep:
  controller.name: [proposed, trajectory, vmc_fixed_swing]
  terrain: [flat, uneven]
  seed: [0, 1, 2, 3, 4]
