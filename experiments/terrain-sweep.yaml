name: terrain-sweep
description: "Sec. 5: terrain z dimension 0.20-0.30 m in 0.02 m steps x the three controllers x 5 terrain seeds"
base:
  terrain: uneven
  duration: 20.0
sweep:
  controller.name: [proposed, trajectory, vmc_fixed_swing]
  terrain.height: [0.20, 0.22, 0.24, 0.26, 0.28, 0.30]
  seed: [0, 1, 2, 3, 4]
