name: physics-sensitivity
description: "Issue 16: is it the controller or the simulator? The headline comparison (three controllers, flat and uneven 0.20 m, 10 seeds of nominal randomized conditions) under one-at-a-time changes of MuJoCo's contact and solver settings (A-contact-settings), the integrator, the timestep, the foot's geometry and the joints' armature, against the reference at the defaults"
base: {duration: 20.0, randomize: nominal}
sweep:
  controller.name: [proposed, trajectory, vmc_fixed_swing]
  terrain: [flat, uneven]
  seed: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
one_at_a_time:
  physics.cone: [elliptic]
  physics.condim: [4, 6]
  physics.impratio: [10.0]
  physics.solref: [[0.01, 1.0], [0.04, 1.0]]          # stiffer / softer contact (time constant [s], damping ratio)
  physics.solimp: [[0.95, 0.99, 0.001, 0.5, 2.0], [0.8, 0.9, 0.001, 0.5, 2.0]]   # harder / more compliant impedance
  physics.solver: [CG, PGS]
  physics.iterations: [10]
  physics.integrator: [Euler, RK4]
  physics.timestep: [0.00125, 0.0005]
  robot.foot.shape: [capsule, box]
  robot.armature: [0.0]                               # no rotor inertia (A-armature; the engine section's model)
