name: neg
base:
  duration: -5
