name: number-bool
base:
  swing: {liftoff_blend: 1}
