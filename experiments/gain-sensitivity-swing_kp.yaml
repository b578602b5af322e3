name: gain-sensitivity-swing_kp
description: "Part of gain-sensitivity: controller.swing_pd.kp at x0.5 and x2 of its default 800 (the default itself is the gain-sensitivity reference); proposed controller, flat and uneven (0.20 m), 5 seeds"
base:
  duration: 20.0
  controller: {name: proposed}
sweep:
  controller.swing_pd.kp: [400, 1600]
  terrain: [flat, uneven]
  seed: [0, 1, 2, 3, 4]
