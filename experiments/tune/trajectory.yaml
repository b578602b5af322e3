name: trajectory
description: "Baseline (i), trajectory planning: its stance PD and its swing PD; ranges /4 .. x4 around the defaults, log-uniform"
controller: trajectory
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
  controller.stance_pd.kp: {low: 250, high: 4000}
  controller.stance_pd.kd: {low: 7.5, high: 120}
  controller.swing_pd.kp: {low: 200, high: 3200}
  controller.swing_pd.kd: {low: 4, high: 64}
