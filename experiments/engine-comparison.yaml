name: engine-comparison
description: "Issue 16: the controller comparison (Fig. 6: three controllers, flat and uneven 0.20 m, 30 seeds of nominal randomized conditions, paired) on MuJoCo and on the second engine, PyBullet, at its own contact defaults (A-bullet); both without joint armature, which Bullet does not have (A-armature), so the two engines simulate the same model"
base: {duration: 20.0, randomize: nominal, robot: {armature: 0.0}}
sweep:
  physics.engine: [mujoco, bullet]
  controller.name: [proposed, trajectory, vmc_fixed_swing]
  terrain: [flat, uneven]
  seed: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29]
