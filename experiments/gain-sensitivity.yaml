name: gain-sensitivity
description: "A-vmc-gains / A-swing-pd: each VMC gain (k_vx, k_h, k_vz, k_psi_y, k_omega_y, k_omega_z) and the swing joint PD (kp, kd) at x0.5 and x2 of its default, one at a time, against the reference at the defaults. Proposed controller, flat and uneven (0.20 m), 5 seeds"
base:
  duration: 20.0
  controller: {name: proposed}
sweep:
  terrain: [flat, uneven]
  seed: [0, 1, 2, 3, 4]
one_at_a_time:  # the factors multiply the schema's defaults (the base sets no gain)
  controller.vmc.k_vx: {times: [0.5, 2]}
  controller.vmc.k_h: {times: [0.5, 2]}
  controller.vmc.k_vz: {times: [0.5, 2]}
  controller.vmc.k_psi_y: {times: [0.5, 2]}
  controller.vmc.k_omega_y: {times: [0.5, 2]}
  controller.vmc.k_omega_z: {times: [0.5, 2]}
  controller.swing_pd.kp: {times: [0.5, 2]}
  controller.swing_pd.kd: {times: [0.5, 2]}
