name: uneven-trot
description: "Sec. 5, second simulation: the proposed controller trotting 20 s over Webots UnevenTerrain, z dimension 0.20 m"
base:
  controller: {name: proposed}
  terrain: uneven
  duration: 20.0
  seed: 0
