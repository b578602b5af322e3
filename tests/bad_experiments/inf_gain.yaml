name: inf-gain
base:
  controller:
    vmc: {k_h: .inf}
