name: mass-model
description: "A-mass: M in eq. 21 as the whole robot (91 kg) or the trunk alone (55 kg); the two VMC controllers (proposed, vmc_fixed_swing), flat and uneven (0.20 m), 5 seeds"
base:
  duration: 20.0
sweep:
  controller.vmc.mass_model: [whole_robot, trunk]
  controller.name: [proposed, vmc_fixed_swing]
  terrain: [flat, uneven]
  seed: [0, 1, 2, 3, 4]
