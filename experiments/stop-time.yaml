name: stop-time
description: 'Sec. 3.3: stop time T_p = mu T_y of the swing (eq. 3); mu = 0 is the composite cycloid of ref. [12]; touchdown impact on flat ground, with the paper''s timed gait and with stance on contact
  (a late touchdown ends the swing, so the stop segment can meet the ground); 10 seeds of nominal randomized conditions'
base: {terrain: flat, duration: 20.0, randomize: nominal}
sweep:
  swing.mu: [0.0, 0.05, 0.1, 0.2]
  gait.stance_on_contact: [false, true]
  controller.name: [proposed]
  seed: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
