name: inf-mass
base:
  robot: {trunk_mass: .inf}
