name: reach
base:
  robot:
    hip_height: 0.8
