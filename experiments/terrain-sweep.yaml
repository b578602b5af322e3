name: terrain-sweep
description: 'Sec. 5: terrain z dimension 0.20-0.30 m in 0.02 m steps x the three controllers x 10 seeds (terrain seed = run seed; nominal randomized conditions)'
base: {terrain: uneven, duration: 20.0, randomize: nominal}
sweep:
  controller.name: [proposed, trajectory, vmc_fixed_swing]
  terrain.height: [0.2, 0.22, 0.24, 0.26, 0.28, 0.3]
  seed: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
