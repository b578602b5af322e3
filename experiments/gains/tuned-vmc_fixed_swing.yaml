# Tuned by `repro tune vmc_fixed_swing` (experiments/tune/vmc_fixed_swing.yaml): controller vmc_fixed_swing,
# the best of 40 completed trials (TPE, sampler seed 0), trial 29,
# objective 2.77263 on 24 training runs per trial (seeds 10000-10005); the hand-picked gains score -6.53193 on the same runs.
# Study database: runs/.tune/vmc_fixed_swing.db; trials: tuned-vmc_fixed_swing.trials.csv; importances: tuned-vmc_fixed_swing.importance.csv.
# Applied over an experiment's base by `overlays: [tuned-vmc_fixed_swing]`. Written by the tool: do not edit.
controller:
  fixed_swing_foot:
  - -0.03309396955456624
  - 0.05768872508837573
  name: vmc_fixed_swing
  swing_pd:
    kd: 18.267551208547804
    kp: 347.95063073190727
  vmc:
    k_h: 2956.1207739585716
    k_omega_x: 20.554566384405156
    k_omega_y: 252.0635090302329
    k_omega_z: 91.54492227966003
    k_phi_x: 165.2485731055462
    k_psi_y: 3822.8011869545767
    k_vx: 940.2360346639116
    k_vz: 756.6741579921527
    mass_model: trunk
