name: tuned-comparison
description: "Issue 15: the controller comparison with every controller at the gains tuned for it with the same budget (repro tune); seeds 0..29, never seen by the tuning (training seeds 10000+)"
include: [tuned-proposed, tuned-trajectory, tuned-vmc_fixed_swing]
