name: paper
description: "Everything the report needs: the controller comparison (Fig. 6) and the terrain-height sweep"
include: [controller-comparison, terrain-sweep]
