name: sweep
sweep:
  seed: []
