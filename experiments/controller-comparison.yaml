name: controller-comparison
description: 'Fig. 6: the three controllers on flat ground and on uneven terrain (0.20 m), 30 seeds, each seed drawing the nominal randomized conditions (the same for every controller: paired)'
base: {duration: 20.0, randomize: nominal}
sweep:
  controller.name: [proposed, trajectory, vmc_fixed_swing]
  terrain: [flat, uneven]
  seed: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29]
