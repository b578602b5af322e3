name: vmc_fixed_swing
description: "Baseline (ii), VMC + fixed swing: its VMC gains, its swing PD, its fixed swing foot pose and M (eq. 21); ranges /4 .. x4 around the defaults, log-uniform"
controller: vmc_fixed_swing
sampler_seed: 0
trials: 40   # the equal budget: 40 trials x 24 runs (4 terrains x 6 seeds) of 10 s for every controller
batch: 4     # trials asked at once; their 96 runs go to the executor together
training:
  duration: 10.0
  stats_start: 1.0
  randomize: nominal
  terrains: [flat, {kind: uneven, height: 0.2}, {kind: uneven, height: 0.25}, {kind: uneven, height: 0.3}]
  seeds: [10000, 10001, 10002, 10003, 10004, 10005]   # disjoint from the evaluated seeds 0..29
objective:   # the same for every controller: mean over the runs of the sum of the terms, maximized
  direction: maximize
  terms:
    - {metric: distance_m, weight: 1.0}                    # metres walked in 10 s (to the end or the fall)
    - {metric: fell, weight: -2.0}                         # a fall costs 2 m
    - {metric: roll_std_deg, weight: -0.25, missing: 10.0} # 1 deg of roll fluctuation costs 0.25 m
    - {metric: pitch_std_deg, weight: -0.25, missing: 10.0}
space:
  controller.vmc.k_vx: {low: 75, high: 1200}
  controller.vmc.k_h: {low: 1000, high: 16000}
  controller.vmc.k_vz: {low: 100, high: 1600}
  controller.vmc.k_phi_x: {low: 150, high: 2400}
  controller.vmc.k_omega_x: {low: 15, high: 240}
  controller.vmc.k_psi_y: {low: 375, high: 6000}
  controller.vmc.k_omega_y: {low: 37.5, high: 600}
  controller.vmc.k_omega_z: {low: 15, high: 240}
  controller.swing_pd.kp: {low: 200, high: 3200}
  controller.swing_pd.kd: {low: 4, high: 64}
  controller.fixed_swing_foot.0: {low: -0.1, high: 0.1, log: false}   # x in the hip frame; default 0: no ratio range
  controller.fixed_swing_foot.1: {low: 0.0125, high: 0.2}   # lift, /4 .. x4 around 0.05 m
  controller.vmc.mass_model: {choices: [whole_robot, trunk]}
