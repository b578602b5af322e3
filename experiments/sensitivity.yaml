name: sensitivity
description: "Issue 7: what the paper leaves unstated (foot shape, roll gains, M of eq. 21, terrain extent, VMC and swing gains, pace) and the robustness map, control latency, the controllers at their tuned gains (issue 15), MuJoCo contact settings and a second engine (issue 16); with stop-time for its report section"
include: [foot-shape, stop-time, roll-gains, mass-model, terrain-scale, gain-sensitivity, robustness-map, pace-gait, latency, tuned-comparison, physics-sensitivity, engine-comparison]
