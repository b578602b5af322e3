name: bool-duration
base:
  duration: true
