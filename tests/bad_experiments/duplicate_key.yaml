name: dup-key
base:
  duration: 2.0
  duration: 3.0
