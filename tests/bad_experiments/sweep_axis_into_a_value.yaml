name: axis-into-value
sweep:
  seed.x: [1]
