# Tuned by `repro tune proposed` (experiments/tune/proposed.yaml): controller proposed,
# the best of 40 completed trials (TPE, sampler seed 0), trial 34,
# objective 3.75985 on 24 training runs per trial (seeds 10000-10005); the hand-picked gains score 2.35842 on the same runs.
# Study database: runs/.tune/proposed.db; trials: tuned-proposed.trials.csv; importances: tuned-proposed.importance.csv.
# Applied over an experiment's base by `overlays: [tuned-proposed]`. Written by the tool: do not edit.
controller:
  name: proposed
  swing_pd:
    kd: 12.589180860442088
    kp: 204.96856258360881
  vmc:
    k_h: 9429.519872519224
    k_omega_x: 220.39498106952652
    k_omega_y: 45.549766779486326
    k_omega_z: 24.207992419847695
    k_phi_x: 252.24794203882817
    k_psi_y: 3958.2471199294637
    k_vx: 484.0640533305728
    k_vz: 255.8197283807473
