name: terrain-scale-20
description: "Part of terrain-scale: a 20 m x 20 m uneven patch (Webots default 50 m), terrain z dimension 0.20-0.30 m, proposed controller, 3 seeds"
base:
  duration: 20.0
  controller: {name: proposed}
  terrain: {kind: uneven, size_x: 20.0, size_y: 20.0}
sweep:
  terrain.height: [0.20, 0.22, 0.24, 0.26, 0.28, 0.30]
  seed: [0, 1, 2]
