name: foot
base:
  robot:
    foot:
      shape: cube
