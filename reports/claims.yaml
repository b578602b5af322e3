# The paper's claims as data, evaluated by repro/report/claims.py (the rules are in its docstring).
# Adding a claim means adding an entry here. Each check compares groups of runs over seeds by their
# means and 95 % bootstrap CIs; "inconclusive" when the CIs overlap where a difference is claimed.
#
# Controllers: proposed = cycloid swing + virtual model stance; trajectory = method (i), ref. [14];
# vmc_fixed_swing = method (ii), ref. [15]. Metric `fell` is a fall rate (0/1 per run).
#
# "Similar" (orientation fluctuation, Sec. 5 first simulation) is defined here, before looking at
# results, as: the 95 % CI of the difference of the mean RMS angles lies within +-0.5 deg, about the
# resolution at which Fig. 6 of the paper could show a difference.

claims:
  - id: flat-roll-vs-i
    source: "Sec. 5, flat terrain"
    quote: "Compared to the method (i), our controller has fewer roll fluctuations"
    checks:
      - experiment: controller-comparison
        metric: roll_rms_deg
        kind: less
        where: {terrain_kind: flat}
        a: {controller: proposed}
        b: {controller: trajectory}

  - id: flat-speed-vs-i
    source: "Sec. 5, flat terrain"
    quote: "Compared to the method (i), our controller has ... a larger forward speed."
    checks:
      - experiment: controller-comparison
        metric: mean_forward_speed_mps
        kind: greater
        where: {terrain_kind: flat}
        a: {controller: proposed}
        b: {controller: trajectory}

  - id: flat-speed-vs-ii
    source: "Sec. 5, flat terrain"
    quote: "Compared to the method (ii), our controller has an apparent improvement of the forward speed"
    checks:
      - experiment: controller-comparison
        metric: mean_forward_speed_mps
        kind: greater
        where: {terrain_kind: flat}
        a: {controller: proposed}
        b: {controller: vmc_fixed_swing}

  - id: flat-orientation-similar-to-ii
    source: "Sec. 5, flat terrain"
    quote: "... when orientation fluctuations are similar."
    note: "similar = CI of the difference of mean roll RMS and of mean pitch RMS within +-0.5 deg"
    checks:
      - experiment: controller-comparison
        metric: roll_rms_deg
        kind: similar
        abs_tol: 0.5
        where: {terrain_kind: flat}
        a: {controller: proposed}
        b: {controller: vmc_fixed_swing}
      - experiment: controller-comparison
        metric: pitch_rms_deg
        kind: similar
        abs_tol: 0.5
        where: {terrain_kind: flat}
        a: {controller: proposed}
        b: {controller: vmc_fixed_swing}

  - id: uneven-speed-vs-i
    source: "Sec. 5, uneven terrain (0.20 m)"
    quote: "Compared to the method (i), our controller has a small advantage of forward speed."
    note: "checks the sign of the advantage, not that it is small (see the table for its size)"
    checks:
      - experiment: controller-comparison
        metric: mean_forward_speed_mps
        kind: greater
        where: {terrain_kind: uneven}
        a: {controller: proposed}
        b: {controller: trajectory}

  - id: uneven-speed-vs-ii
    source: "Sec. 5, uneven terrain (0.20 m)"
    quote: "Compared to the method (ii), our controller has a larger forward speed"
    checks:
      - experiment: controller-comparison
        metric: mean_forward_speed_mps
        kind: greater
        where: {terrain_kind: uneven}
        a: {controller: proposed}
        b: {controller: vmc_fixed_swing}

  - id: uneven-balance-vs-ii
    source: "Sec. 5, uneven terrain (0.20 m)"
    quote: "Compared to the method (ii), our controller ... could keep balance."
    note: "(ii) falls more often than the proposed controller, and the proposed controller never falls"
    checks:
      - experiment: controller-comparison
        metric: fell
        kind: greater
        where: {terrain_kind: uneven}
        a: {controller: vmc_fixed_swing}
        b: {controller: proposed}
      - experiment: controller-comparison
        metric: fell
        kind: at_most
        value: 0.0
        where: {terrain_kind: uneven}
        a: {controller: proposed}

  - id: slip-above-0.24
    source: "Sec. 5, terrain sweep"
    quote: "The robot gets easier slip when the z dimension is more than 0.24m."
    note: "proposed controller; stance-foot slip speed pooled over heights 0.26-0.30 m vs 0.20-0.24 m"
    checks:
      - experiment: terrain-sweep
        metric: stance_slip_mps
        kind: greater
        where: {controller: proposed}
        a: {terrain_height: {gt: 0.24}}
        b: {terrain_height: {le: 0.24}}

  - id: falls-above-0.24
    source: "Sec. 5, terrain sweep"
    quote: "The robot gets easier slip when the z dimension is more than 0.24m."
    note: "the consequence of slipping: fall rate of the proposed controller above vs at or below 0.24 m"
    checks:
      - experiment: terrain-sweep
        metric: fell
        kind: greater
        where: {controller: proposed}
        a: {terrain_height: {gt: 0.24}}
        b: {terrain_height: {le: 0.24}}

  - id: roll-uneven-vs-flat
    source: "Sec. 5, uneven terrain"
    quote: "Compared to flat terrain movement, the roll angle of the body has a larger fluctuation."
    checks:
      - experiment: controller-comparison
        metric: roll_rms_deg
        kind: greater
        where: {controller: proposed}
        a: {terrain_kind: uneven}
        b: {terrain_kind: flat}

  - id: stop-time-impact
    source: "Sec. 3.3"
    quote: "This trajectory could reduce the impact against the floor."
    note: "stop time mu = 1/20 against mu = 0 (the composite cycloid of ref. [12]), proposed, flat ground"
    checks:
      - experiment: stop-time
        metric: peak_touchdown_force_n
        kind: less
        where: {controller: proposed, terrain_kind: flat}
        a: {axis_swing.mu: 0.05}
        b: {axis_swing.mu: 0.0}
