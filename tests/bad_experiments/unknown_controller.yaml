name: ctrl
base:
  controller:
    name: mpc
