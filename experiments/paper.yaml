name: paper
description: "Everything the report needs: the controller comparison (Fig. 6), the terrain-height sweep, the stop-time sweep (Sec. 3.3), push recovery and the contact-model ablation"
include: [controller-comparison, terrain-sweep, stop-time, push-recovery, contact-model]
