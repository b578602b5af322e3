name: contact-model
description: 'A-contact ablation: flat ground as MuJoCo''s plane against the zero-amplitude heightfield every other experiment uses; the three controllers, 10 seeds of nominal randomized conditions'
base: {duration: 20.0, randomize: nominal}
sweep:
  terrain: [plane, flat]
  controller.name: [proposed, trajectory, vmc_fixed_swing]
  seed: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
