name: sweepbad
sweep:
  terrain.height: [0.2, -1.0]
base:
  terrain: uneven
