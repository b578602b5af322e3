name: zip-unequal
zip:
  terrain.size_x: [10.0, 20.0]
  terrain.size_y: [10.0]
base:
  terrain: {kind: uneven}
