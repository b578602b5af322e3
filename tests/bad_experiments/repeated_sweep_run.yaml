name: same-run
sweep:
  seed: [1, 1.0]
