name: mu
base:
  swing:
    mu: 0.3
