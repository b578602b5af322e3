name: engine-comparison
description: "Issue 16: the controller comparison (Fig. 6: three controllers, flat and uneven 0.20 m, 30 seeds of nominal randomized conditions, paired) on the second engine, PyBullet, at its own contact defaults (A-bullet); the MuJoCo side is controller-comparison itself"
base: {duration: 20.0, randomize: nominal, physics: {engine: bullet}}
sweep:
  controller.name: [proposed, trajectory, vmc_fixed_swing]
  terrain: [flat, uneven]
  seed: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29]
