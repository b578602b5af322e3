name: paper
description: "Everything the report needs: the controller comparison (Fig. 6), the terrain-height sweep and the stop-time sweep (Sec. 3.3)"
include: [controller-comparison, terrain-sweep, stop-time]
