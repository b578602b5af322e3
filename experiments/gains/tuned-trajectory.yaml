# Tuned by `repro tune trajectory` (experiments/tune/trajectory.yaml): controller trajectory,
# the best of 40 completed trials (TPE, sampler seed 0), trial 37,
# objective 3.28366 on 24 training runs per trial (seeds 10000-10005); the hand-picked gains score 0.791119 on the same runs.
# Study database: runs/.tune/trajectory.db; trials: tuned-trajectory.trials.csv; importances: tuned-trajectory.importance.csv.
# Applied over an experiment's base by `overlays: [tuned-trajectory]`. Written by the tool: do not edit.
controller:
  name: trajectory
  stance_pd:
    kd: 19.654068957788233
    kp: 381.9806433533425
  swing_pd:
    kd: 8.501338279830524
    kp: 375.99344769156846
