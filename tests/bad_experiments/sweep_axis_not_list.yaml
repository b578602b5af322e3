name: list-axis
sweep:
  seed: 3
