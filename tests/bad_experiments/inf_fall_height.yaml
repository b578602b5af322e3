name: inf-fall
base:
  fall: {min_height: .inf}
