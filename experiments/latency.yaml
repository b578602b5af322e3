name: latency
description: 'A-dispersion: control latency of 0, 1 and 2 physics steps (0, 2.5 and 5 ms, the last a whole control period), the three controllers on flat ground, 10 seeds of the nominal randomized conditions
  otherwise'
base:
  terrain: flat
  duration: 20.0
  randomize:
    friction_scale: {dist: uniform, low: 0.8, high: 1.2}
    trunk_mass_scale: {dist: normal, mean: 1.0, std: 0.05, low: 0.9, high: 1.1}
    com_offset_m: {dist: uniform, low: -0.02, high: 0.02}
    link_mass_scale: {dist: normal, mean: 1.0, std: 0.05, low: 0.9, high: 1.1}
    motor_strength_scale: {dist: uniform, low: 0.9, high: 1.1}
    latency_s: {dist: uniform, low: 0.0, high: 0.0025}
    init_tilt_deg: {dist: normal, mean: 0.0, std: 0.5, low: -2.0, high: 2.0}
    init_velocity_mps: {dist: normal, mean: 0.0, std: 0.05, low: -0.15, high: 0.15}
sweep:
  randomize.latency_s:
  - {low: 0.0, high: 0.0}
  - {low: 0.0025, high: 0.0025}
  - {low: 0.005, high: 0.005}
  controller.name: [proposed, trajectory, vmc_fixed_swing]
  seed: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
