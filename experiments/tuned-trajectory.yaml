name: tuned-trajectory
description: 'Issue 15: the controller comparison (30 held-out seeds, nominal randomized conditions, flat and uneven 0.20 m) for trajectory at its tuned gains (experiments/gains/tuned-trajectory.yaml, from `repro tune trajectory`)'
overlays: [tuned-trajectory]
base: {duration: 20.0, randomize: nominal, controller: {name: trajectory}}
sweep:
  terrain: [flat, uneven]
  seed: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29]
