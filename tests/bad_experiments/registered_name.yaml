name: controller-comparison
description: reuses the name of experiments/controller-comparison.yaml
base: {duration: 1.0, stats_start: 0.5}
