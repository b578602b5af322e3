name: tuned-vmc_fixed_swing
description: 'Issue 15: the controller comparison (30 held-out seeds, nominal randomized conditions, flat and uneven 0.20 m) for vmc_fixed_swing at its tuned gains (experiments/gains/tuned-vmc_fixed_swing.yaml, from `repro tune vmc_fixed_swing`)'
overlays: [tuned-vmc_fixed_swing]
base: {duration: 20.0, randomize: nominal, controller: {name: vmc_fixed_swing}}
sweep:
  terrain: [flat, uneven]
  seed: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29]
