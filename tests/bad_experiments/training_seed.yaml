name: training-seed
sweep:
  seed: [0, 10000]
