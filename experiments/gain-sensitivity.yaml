name: gain-sensitivity
description: "A-vmc-gains / A-swing-pd: each VMC gain (k_vx, k_h, k_vz, k_psi_y, k_omega_y, k_omega_z) and the swing joint PD (kp, kd) at x0.5 and x2 of its default, one at a time (the included gain-sensitivity-* files); this file is the reference at the defaults. Proposed controller, flat and uneven (0.20 m), 5 seeds"
include: [gain-sensitivity-k_vx, gain-sensitivity-k_h, gain-sensitivity-k_vz, gain-sensitivity-k_psi_y, gain-sensitivity-k_omega_y, gain-sensitivity-k_omega_z, gain-sensitivity-swing_kp, gain-sensitivity-swing_kd]
base:
  duration: 20.0
  controller: {name: proposed}
sweep:
  terrain: [flat, uneven]
  seed: [0, 1, 2, 3, 4]
