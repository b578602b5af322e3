name: repeated
sweep:
  seed: [0, 0, 0]
