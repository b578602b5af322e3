name: inf-noise
base:
  noise: {gyro_rad_s: .inf}
