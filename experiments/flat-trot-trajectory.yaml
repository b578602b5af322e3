name: flat-trot-trajectory
description: "Baseline (i), ref. [14]: planned trajectories for swing and stance legs under joint PD, 20 s on flat ground"
base:
  controller: {name: trajectory}
  terrain: flat
  duration: 20.0
  seed: 0
