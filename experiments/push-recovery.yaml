name: push-recovery
description: 'Robustness: one sagittal or lateral push on the trunk (0-80 N s, as a constant force over 0.1 s) at a random time in t = 5-6 s (a random gait phase, the same per seed at every impulse), the
  three controllers on flat ground, 10 seeds of the nominal randomized conditions; survival against impulse'
base:
  terrain: flat
  duration: 10.0
  randomize:
    friction_scale: {dist: uniform, low: 0.8, high: 1.2}
    trunk_mass_scale: {dist: normal, mean: 1.0, std: 0.05, low: 0.9, high: 1.1}
    com_offset_m: {dist: uniform, low: -0.02, high: 0.02}
    link_mass_scale: {dist: normal, mean: 1.0, std: 0.05, low: 0.9, high: 1.1}
    motor_strength_scale: {dist: uniform, low: 0.9, high: 1.1}
    latency_s: {dist: uniform, low: 0.0, high: 0.0025}
    init_tilt_deg: {dist: normal, mean: 0.0, std: 0.5, low: -2.0, high: 2.0}
    init_velocity_mps: {dist: normal, mean: 0.0, std: 0.05, low: -0.15, high: 0.15}
    push:
      impulse_ns: {low: 0.0, high: 0.0}
      direction: sagittal
      time_s: {low: 5.0, high: 6.0}
      duration_s: 0.1
sweep:
  randomize.push.impulse_ns:
  - {low: 0.0, high: 0.0}
  - {low: 20.0, high: 20.0}
  - {low: 40.0, high: 40.0}
  - {low: 60.0, high: 60.0}
  - {low: 80.0, high: 80.0}
  randomize.push.direction: [sagittal, lateral]
  controller.name: [proposed, trajectory, vmc_fixed_swing]
  seed: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
