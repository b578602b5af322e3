name: pace-gait
description: "Sec. 4.1 names the pace gait, for which Q (eqs. 16-20) is singular at every foot position; pace is solved by least squares (automatic), trot by Q^-1; proposed controller, flat ground, 5 seeds"
base:
  duration: 20.0
  controller: {name: proposed}
  terrain: flat
sweep:
  gait.name: [trot, pace]
  seed: [0, 1, 2, 3, 4]
