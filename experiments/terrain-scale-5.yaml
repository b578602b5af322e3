name: terrain-scale-5
description: "Part of terrain-scale: a 5 m x 5 m uneven patch (Webots default 50 m), terrain z dimension 0.20-0.30 m, proposed controller, 3 seeds; the 20 s walk (~8 m) runs off the patch edge onto a plane at its minimum height"
base:
  duration: 20.0
  controller: {name: proposed}
  terrain: {kind: uneven, size_x: 5.0, size_y: 5.0}
sweep:
  terrain.height: [0.20, 0.22, 0.24, 0.26, 0.28, 0.30]
  seed: [0, 1, 2]
