name: nan-foot
base:
  controller:
    name: vmc_fixed_swing
    fixed_swing_foot: [.nan, 0.05]
