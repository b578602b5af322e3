name: terrain-scale
description: "A-terrain: extent of the square uneven patch, the Webots default 50 m x 50 m and 20, 10, 5 m (the noise spans one base cell whatever the size, so smaller = steeper); terrain z dimension 0.20-0.30 m, proposed controller, 3 seeds. Patches under ~17 m are shorter than the 20 s walk (~8 m): beyond the edge is a plane at the patch minimum"
base:
  duration: 20.0
  controller: {name: proposed}
  terrain: {kind: uneven}
zip:  # square patches: both sides together
  terrain.size_x: [50.0, 20.0, 10.0, 5.0]
  terrain.size_y: [50.0, 20.0, 10.0, 5.0]
sweep:
  terrain.height: [0.20, 0.22, 0.24, 0.26, 0.28, 0.30]
  seed: [0, 1, 2]
