name: two-forms
sweep:
  seed: [0, 1]
zip:
  seed: [2, 3]
