# The paper's claims as data, evaluated by repro/report/claims.py (the rules are in its docstring).
# Adding a claim means adding an entry here, with its margin and the reason for it.
#
# Every check gives an effect with a 95 % interval: for two groups the mean difference a - b, paired by
# seed (common random numbers: every controller sees the same randomized conditions per seed) with a
# Student-t interval, or Welch's interval where the runs cannot be paired; fall rates get score
# intervals (Wilson, Newcombe). One rule for every kind: supported when the interval lies entirely
# beyond the margin on the claimed side, refuted when it lies entirely on the other side (for a claimed
# difference: the opposite, or an effect smaller than the margin), inconclusive when it straddles it.
#
# THE MARGINS WERE WRITTEN BEFORE THE RUNS OF THE NEW PROTOCOL (issue 14: randomized conditions and
# pushes, paired by seed). They come from the reasons stated in this file before that protocol existed,
# converted one to one: the 5 % minimum effect of every greater/less check (`min_rel_effect`, from the
# physics timestep study) became `margin_rel: 0.05`; the +-0.5 deg "similar" tolerance (Fig. 6 resolution)
# and the +-0.05 deg roll-gains tolerance became `margin`; thresholds keep their values, except where
# "never falls" (at_most 0.0) became "falls in fewer than half of the runs" (see those checks). No margin
# may be changed after looking at a result of the new protocol; a changed margin is a new claim.
#
# Controllers: proposed = cycloid swing + virtual model stance; trajectory = method (i), ref. [14];
# vmc_fixed_swing = method (ii), ref. [15]. Metric `fell` is a fall rate (0/1 per run).
#
# Reasons, referenced by the checks below:
# - 5 % (margin_rel 0.05): 5 % is the tolerance within which the physics timestep study (repro bench)
#   calls two simulations the same, so a smaller difference is within the simulation's numerical
#   uncertainty and is not the claimed effect. (First added after the first full run showed near-zero-width
#   CIs on flat ground, where seeds differed only by a 0.5 deg initial tilt; kept unchanged since.)
# - 0.5 deg: "similar" orientation fluctuation (Sec. 5, first simulation), defined before looking at results
#   as a difference of mean RMS angles within +-0.5 deg, about the resolution at which Fig. 6 of the paper
#   could show a difference.
# - fall rates: the 5 % minimum effect read on the rate's own 0-1 scale (0.05, five percentage points),
#   since 5 % of a zero fall rate would be no margin at all.

# The default for greater/less checks that set no margin (every check below sets its own).
defaults:
  margin_rel: 0.05
  margin_reason: "the tolerance of the physics timestep study (repro bench): a smaller difference is within the simulation's numerical uncertainty"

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
        margin_rel: 0.05
        margin_reason: "the tolerance of the physics timestep study (repro bench): a smaller difference is within the simulation's numerical uncertainty"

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
        margin_rel: 0.05
        margin_reason: "the tolerance of the physics timestep study (repro bench): a smaller difference is within the simulation's numerical uncertainty"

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
        margin_rel: 0.05
        margin_reason: "the tolerance of the physics timestep study (repro bench): a smaller difference is within the simulation's numerical uncertainty"

  - id: flat-orientation-similar-to-ii
    source: "Sec. 5, flat terrain"
    quote: "... when orientation fluctuations are similar."
    note: "similar = CI of the difference of mean roll RMS and of mean pitch RMS within +-0.5 deg"
    checks:
      - experiment: controller-comparison
        metric: roll_rms_deg
        kind: similar
        where: {terrain_kind: flat}
        a: {controller: proposed}
        b: {controller: vmc_fixed_swing}
        margin: 0.5
        margin_reason: "equivalence band +-0.5 deg: about the resolution at which Fig. 6 of the paper could show a difference (defined before looking at results)"
      - experiment: controller-comparison
        metric: pitch_rms_deg
        kind: similar
        where: {terrain_kind: flat}
        a: {controller: proposed}
        b: {controller: vmc_fixed_swing}
        margin: 0.5
        margin_reason: "equivalence band +-0.5 deg: about the resolution at which Fig. 6 of the paper could show a difference (defined before looking at results)"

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
        margin_rel: 0.05
        margin_reason: "the tolerance of the physics timestep study (repro bench): a smaller difference is within the simulation's numerical uncertainty"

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
        margin_rel: 0.05
        margin_reason: "the tolerance of the physics timestep study (repro bench): a smaller difference is within the simulation's numerical uncertainty"

  - id: uneven-balance-vs-ii
    source: "Sec. 5, uneven terrain (0.20 m)"
    quote: "Compared to the method (ii), our controller ... could keep balance."
    note: "(ii) falls more often than the proposed controller (by at least 5 percentage points), and the proposed controller falls in fewer than half of the runs"
    checks:
      - experiment: controller-comparison
        metric: fell
        kind: greater
        where: {terrain_kind: uneven}
        a: {controller: vmc_fixed_swing}
        b: {controller: proposed}
        margin: 0.05
        margin_reason: "fall rates: the 5 % minimum effect on the rate's 0-1 scale (five percentage points); 5 % of a zero fall rate would be no margin"
      - experiment: controller-comparison
        metric: fell
        kind: at_most
        value: 0.5
        where: {terrain_kind: uneven}
        a: {controller: proposed}
        margin_reason: "keeps balance = falls in fewer than half of the runs, the mirror of finding-point-feet-fall's 'falls more often than not' (at_least 0.5); the former 'never falls' (at_most 0.0) cannot be shown by any finite number of runs with a valid interval (0/5 falls: Wilson upper bound 0.43, 0/30: 0.11)"

  - id: slip-above-0.24
    source: "Sec. 5, terrain sweep"
    quote: "The robot gets easier slip when the z dimension is more than 0.24m."
    note: "proposed controller; stance-foot slip speed pooled over heights 0.26-0.30 m vs 0.20-0.24 m"
    checks:
      - experiment: terrain-sweep
        metric: contact_slip_mps
        kind: greater
        where: {controller: proposed}
        a: {terrain_height: {gt: 0.24}}
        b: {terrain_height: {le: 0.24}}
        margin_rel: 0.05
        margin_reason: "the tolerance of the physics timestep study (repro bench): a smaller difference is within the simulation's numerical uncertainty"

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
        margin: 0.05
        margin_reason: "fall rates: the 5 % minimum effect on the rate's 0-1 scale (five percentage points); 5 % of a zero fall rate would be no margin"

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
        margin_rel: 0.05
        margin_reason: "the tolerance of the physics timestep study (repro bench): a smaller difference is within the simulation's numerical uncertainty"

  # Re-registered with the physics-rate metrics (issue 13), before the stop-time runs with the stance
  # switch were made. The old metric (peak force 50 ms after the control-rate contact flag) caught the
  # stance load, not the impact. Seen before writing these: one pilot run per mu (seed 0, timed gait),
  # where every touchdown came 32.5 ms before the end of the swing.
  - id: stop-time-impact
    source: "Sec. 3.3"
    quote: "This trajectory could reduce the impact against the floor."
    note: "stop time mu = 1/20 against mu = 0 (the composite cycloid of ref. [12]), proposed, flat ground, the paper's timed gait: touchdown force peak (30 ms window) minus the leg's steady stance load"
    checks:
      - experiment: stop-time
        metric: touchdown_impact_n
        kind: less
        where: {controller: proposed, terrain_kind: flat, axis_gait.stance_on_contact: false}
        a: {axis_swing.mu: 0.05}
        b: {axis_swing.mu: 0.0}
        margin_rel: 0.05
        margin_reason: "the tolerance of the physics timestep study (repro bench): a smaller difference is within the simulation's numerical uncertainty"

  - id: stop-time-impact-on-contact
    source: "Sec. 3.3"
    quote: "This trajectory could reduce the impact against the floor."
    note: "as stop-time-impact, with stance on contact (a touchdown after half the swing ends it), where the impact is the load taken at touchdown"
    checks:
      - experiment: stop-time
        metric: touchdown_impact_n
        kind: less
        where: {controller: proposed, terrain_kind: flat, axis_gait.stance_on_contact: true}
        a: {axis_swing.mu: 0.05}
        b: {axis_swing.mu: 0.0}
        margin_rel: 0.05
        margin_reason: "the tolerance of the physics timestep study (repro bench): a smaller difference is within the simulation's numerical uncertainty"

  - id: stop-time-touchdown-speed
    source: "Sec. 3.3"
    quote: "in order to make the horizontal velocity become zero before the vertical velocity"
    note: "the mechanism behind the impact claim: the foot lands slower with the stop time (mu = 1/20 vs 0, timed gait)"
    checks:
      - experiment: stop-time
        metric: touchdown_speed_mps
        kind: less
        where: {controller: proposed, terrain_kind: flat, axis_gait.stance_on_contact: false}
        a: {axis_swing.mu: 0.05}
        b: {axis_swing.mu: 0.0}
        margin_rel: 0.05
        margin_reason: "the tolerance of the physics timestep study (repro bench): a smaller difference is within the simulation's numerical uncertainty"

  - id: stop-time-can-act
    source: "Sec. 3.3"
    quote: "The acceleration and velocity on x axis are 0 at the time of t in [0, 1/20 T_y) and t in [19/20 T_y, T_y)"
    note: "the stop segment can only soften a touchdown that happens in it: at mu = 1/20 (timed gait) at least half of the touchdowns come after 19/20 T_y"
    checks:
      - experiment: stop-time
        metric: touchdown_in_stop_fraction
        kind: at_least
        value: 0.5
        where: {controller: proposed, terrain_kind: flat, axis_gait.stance_on_contact: false}
        a: {axis_swing.mu: 0.05}
        margin_reason: "'at least half of the touchdowns' in the stop segment: the stop time can only soften most touchdowns if most happen in it (value written with the claim, before the stop-time runs)"

  # --- Findings of the sensitivity experiments (issue 7; reports section "Sensitivity"), written as checks
  # before the full runs. The roll "no effect" tolerance, +-0.05 deg on the CI of the difference of mean
  # roll RMS, is a quarter of the flat-ground roll RMS in the reproduction notes (0.21 deg).

  - id: finding-roll-gains-no-effect
    source: "finding (A-roll), eq. 23"
    quote: "We use a virtual spring-damper model to adjust the row pitch yaw (RPY) angle, height, and velocity of the torso"
    note: "finding: roll gains 0 / 0 and 3x (1800 / 180) against the default 600 / 60 change the proposed controller's roll RMS by less than +-0.05 deg; supported = the roll terms have no effect"
    checks:
      - experiment: roll-gains
        metric: roll_rms_deg
        kind: similar
        where: {terrain_kind: flat}
        a: {axis_controller.vmc.k_phi_x: 0.0, axis_controller.vmc.k_omega_x: 0.0}
        b: {axis_controller.vmc.k_phi_x: 600.0, axis_controller.vmc.k_omega_x: 60.0}
        margin: 0.05
        margin_reason: "no-effect band +-0.05 deg: a quarter of the flat-ground roll RMS in the reproduction notes (0.21 deg), written before the full runs"
      - experiment: roll-gains
        metric: roll_rms_deg
        kind: similar
        where: {terrain_kind: flat}
        a: {axis_controller.vmc.k_phi_x: 1800.0, axis_controller.vmc.k_omega_x: 180.0}
        b: {axis_controller.vmc.k_phi_x: 600.0, axis_controller.vmc.k_omega_x: 60.0}
        margin: 0.05
        margin_reason: "no-effect band +-0.05 deg: a quarter of the flat-ground roll RMS in the reproduction notes (0.21 deg), written before the full runs"
      - experiment: roll-gains
        metric: roll_rms_deg
        kind: similar
        where: {terrain_kind: uneven}
        a: {axis_controller.vmc.k_phi_x: 0.0, axis_controller.vmc.k_omega_x: 0.0}
        b: {axis_controller.vmc.k_phi_x: 600.0, axis_controller.vmc.k_omega_x: 60.0}
        margin: 0.05
        margin_reason: "no-effect band +-0.05 deg: a quarter of the flat-ground roll RMS in the reproduction notes (0.21 deg), written before the full runs"
      - experiment: roll-gains
        metric: roll_rms_deg
        kind: similar
        where: {terrain_kind: uneven}
        a: {axis_controller.vmc.k_phi_x: 1800.0, axis_controller.vmc.k_omega_x: 180.0}
        b: {axis_controller.vmc.k_phi_x: 600.0, axis_controller.vmc.k_omega_x: 60.0}
        margin: 0.05
        margin_reason: "no-effect band +-0.05 deg: a quarter of the flat-ground roll RMS in the reproduction notes (0.21 deg), written before the full runs"

  - id: finding-point-feet-fall
    source: "finding (A-foot), Sec. 3.2"
    quote: "In our quadruped model, each leg has two joints, which locate at the hip and knee."
    note: "finding: with point-like (sphere, radius 0.03 m) feet and pitch joints only, the proposed controller falls on flat ground more often than not (fall rate at least 0.5)"
    checks:
      - experiment: foot-shape-sphere
        metric: fell
        kind: at_least
        value: 0.5
        where: {controller: proposed, terrain_kind: flat}
        a: {}
        margin_reason: "'more often than not': a fall rate of at least one half (value written with the finding, before the full runs)"

  - id: finding-trunk-mass-slower
    source: "finding (A-mass), eq. 21"
    quote: "Here, for simplification, we ignore the inertia of the robot's legs."
    note: "finding: M in eq. 21 as the trunk's 55 kg (legs ignored) instead of the whole robot's 91 kg makes the proposed controller walk slower on flat ground"
    checks:
      - experiment: mass-model
        metric: mean_forward_speed_mps
        kind: less
        where: {controller: proposed, terrain_kind: flat}
        a: {axis_controller.vmc.mass_model: trunk}
        b: {axis_controller.vmc.mass_model: whole_robot}
        margin_rel: 0.05
        margin_reason: "the tolerance of the physics timestep study (repro bench): a smaller difference is within the simulation's numerical uncertainty"

  - id: pace-keeps-balance
    source: "Sec. 4.1"
    quote: "For the pace gait, the set of u and v is always picked up from ipsilateral pairs"
    note: "the paper writes its stance control for pace too; checked: the proposed controller paces 20 s on flat ground without falling in most runs (fall rate below 0.5; Q is singular for pace, forces by least squares)"
    checks:
      - experiment: pace-gait
        metric: fell
        kind: at_most
        value: 0.5
        a: {gait: pace}
        margin_reason: "keeps balance = falls in fewer than half of the runs, as in uneven-balance-vs-ii (a zero fall rate cannot be shown by finitely many runs)"

  - id: slip-above-0.24-20m-patch
    source: "Sec. 5, terrain sweep"
    quote: "The robot gets easier slip when the z dimension is more than 0.24m."
    note: "the slip claim on a 20 m x 20 m patch (the noise spans one cell whatever the extent: 2.5x steeper than the 50 m default; the 20 s walk stays on it); proposed controller, heights 0.26-0.30 vs 0.20-0.24 m"
    checks:
      - experiment: terrain-scale
        metric: contact_slip_mps
        kind: greater
        where: {controller: proposed, terrain_size_x: 20.0}
        a: {terrain_height: {gt: 0.24}}
        b: {terrain_height: {le: 0.24}}
        margin_rel: 0.05
        margin_reason: "the tolerance of the physics timestep study (repro bench): a smaller difference is within the simulation's numerical uncertainty"
