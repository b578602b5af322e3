name: dt
base:
  physics:
    timestep: 0.003
