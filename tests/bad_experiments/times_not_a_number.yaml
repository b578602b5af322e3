name: oat-times
one_at_a_time:
  controller.name: {times: [2]}
