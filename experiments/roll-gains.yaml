name: roll-gains
description: "A-roll: roll stiffness K_phi_x and damping K_omega_x of eq. 23 at 0, the default (600 / 60) and 3x the default, the full 3 x 3 grid (its diagonal is the coupled 0 / 1x / 3x design); proposed controller, flat and uneven (0.20 m), 3 seeds. Does roll control act at all?"
base:
  duration: 20.0
  controller: {name: proposed}
sweep:
  controller.vmc.k_phi_x: [0.0, 600.0, 1800.0]
  controller.vmc.k_omega_x: [0.0, 60.0, 180.0]
  terrain: [flat, uneven]
  seed: [0, 1, 2]
