name: oat-form
one_at_a_time:
  controller.vmc.k_vx: {factor: [2]}
