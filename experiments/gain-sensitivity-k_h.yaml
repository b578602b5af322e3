name: gain-sensitivity-k_h
description: "Part of gain-sensitivity: controller.vmc.k_h at x0.5 and x2 of its default 4000 (the default itself is the gain-sensitivity reference); proposed controller, flat and uneven (0.20 m), 5 seeds"
base:
  duration: 20.0
  controller: {name: proposed}
sweep:
  controller.vmc.k_h: [2000, 8000]
  terrain: [flat, uneven]
  seed: [0, 1, 2, 3, 4]
