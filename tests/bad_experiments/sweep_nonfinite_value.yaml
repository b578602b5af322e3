name: inf-sweep
sweep:
  init.height_offset: [0.0, -.inf]
