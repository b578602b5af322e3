name: sweepkey
sweep:
  controler.name: [proposed]
