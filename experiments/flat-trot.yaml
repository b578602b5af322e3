name: flat-trot
description: "Sec. 5, first simulation: the proposed controller (cycloid swing + virtual model stance) trotting 20 s on flat ground"
base:
  controller: {name: proposed}
  terrain: flat
  duration: 20.0
  seed: 0
