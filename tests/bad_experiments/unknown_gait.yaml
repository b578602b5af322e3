name: gait
base:
  gait:
    name: gallop
