name: flat-trot-fixed-swing
description: "Baseline (ii), ref. [15]: virtual model stance, swing legs held at fixed joint values, 20 s on flat ground"
base:
  controller: {name: vmc_fixed_swing}
  terrain: flat
  duration: 20.0
  seed: 0
