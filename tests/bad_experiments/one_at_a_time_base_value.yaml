name: oat-base
one_at_a_time:
  controller.vmc.k_vx: [150.0]
  controller.vmc.k_h: {times: [0.5, 1]}
