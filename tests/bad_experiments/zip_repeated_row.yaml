name: zip-repeat
zip:
  seed: [0, 1, 0]
  swing.mu: [0.05, 0.1, 0.05]
