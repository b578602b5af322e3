name: bool-seed
sweep:
  seed: [true, false]
