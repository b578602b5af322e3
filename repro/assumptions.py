"""The assumptions register: every value the paper leaves out or states inconsistently, with why.

`value` is read from the live defaults in repro.config.schema where there is one, so the register
cannot drift from the code. `repro assumptions` prints it; the report includes it.
"""

from __future__ import annotations

from dataclasses import dataclass

from repro.config.schema import ControllerConfig, RunConfig, UnevenTerrain
from repro.model.robot import total_mass


@dataclass(frozen=True)
class Assumption:
    key: str
    topic: str
    value: str
    paper: str
    reason: str


def _register() -> list[Assumption]:
    d = RunConfig()
    c = ControllerConfig()
    g = c.vmc
    u = UnevenTerrain()
    return [
        Assumption(
            "A-foot", "foot shape",
            f"{d.robot.foot.shape}, radius {d.robot.foot.radius} m, half-width {d.robot.foot.half_width} m (across the body)",
            "not given; the kinematics imply a point foot",
            "With two pitch joints per leg nothing can act about the support diagonal: sphere feet fall sideways "
            "within seconds (tests/test_episode.py). A cylinder lying across the body gives a support line; "
            "0.08 m half-width trotted on flat ground in our runs, 0.03 m did not (reproduction notes; varied in "
            "the foot-shape experiment).",
        ),
        Assumption(
            "A-vmc-gains", "virtual model gains (eq. 23)",
            f"K_vx {g.k_vx}, K_h {g.k_h}, K_vz {g.k_vz}, K_phi {g.k_phi_x}, K_omega_x {g.k_omega_x}, "
            f"K_psi {g.k_psi_y}, K_omega_y {g.k_omega_y}, K_omega_z {g.k_omega_z}",
            "not given",
            "Values measured to trot before this project started (reproduction notes); not tuned per claim. "
            "The gain-sensitivity experiment varies each by x0.5 and x2.",
        ),
        Assumption(
            "A-roll", "roll control",
            "kept as in eq. 23; it has no effect",
            "T_x regulates roll",
            "Q^-1 realises most of T_x through lateral foot forces f_y, which a leg with pitch joints alone cannot "
            "apply (J^T drops f_y). Measured on flat-trot, 10 s: roll gains x0 and x3 change the roll trace by at "
            "most 0.00004 and 0.0013 deg against the default (the roll-gain experiment repeats this over seeds).",
        ),
        Assumption(
            "A-swing-pd", "swing joint PD",
            f"kp {c.swing_pd.kp} N m/rad, kd {c.swing_pd.kd} N m s/rad, with velocity feed-forward J^-1 dp",
            "IK gives joint targets; the tracking law is not given",
            "The paper assumes the foot follows its plan. Lowest kp of {400, 600, 800, 1000, 1500} (kd = 0.02 kp) "
            "whose swing tracking RMS on flat-trot is below 1 cm: 400/12 gave 1.28 cm, 600/12 1.01 cm, 800/16 0.79 cm. "
            "Stiffer swing legs walk slightly slower (0.386 -> 0.362 m/s from 400 to 1500). Fragile in kd: doubling "
            "kd to 32 made the robot fall in 5/5 runs on flat and on uneven ground (gain-sensitivity experiment).",
        ),
        Assumption(
            "A-stance-pd", "baseline (i) stance joint PD",
            f"kp {c.stance_pd.kp} N m/rad, kd {c.stance_pd.kd} N m s/rad",
            "ref. [14]: trajectory planning for stance legs, gains not given",
            "Smallest of kp in {400, 1000, 2000, 4000} for which the trunk sags less than 2 cm below the planned "
            "height on flat ground (400 sagged 2.6 cm and the swing feet dragged); chosen before comparing.",
        ),
        Assumption(
            "A-fixed-swing", "baseline (ii) fixed swing values",
            f"the IK of the foot at x = {c.fixed_swing_foot[0]} m, lifted {c.fixed_swing_foot[1]} m under the hip",
            "ref. [15]: fixed values for swing legs, values not given",
            "The apex of the paper's own swing trajectory: a neutral choice, not tuned.",
        ),
        Assumption(
            "A-baseline-swing", "baseline (i) swing trajectory",
            "the same eqs. 3-5 as the proposed controller",
            "ref. [14]'s own trajectory is not described",
            "Keeps the comparison about the stance control, which is where the paper says the methods differ.",
        ),
        Assumption(
            "A-eq1-h", "h of eq. 1 (foot frame below the hip)",
            "the measured h_b of Sec. 4.2 (mean depth of the stance feet below the hips)",
            "'the height from the hip joint to the ground'; 0.6 m in Sec. 3.4",
            "With a constant 0.6 m the swing started and ended 2 cm off the ground the robot stood on (VMC holds "
            "h_b ~0.62 m): late touchdowns, 1208 N mean touchdown peaks and 0.065 m/s slip, against 278 N and "
            "0.018 m/s with the measured height (measured with the first metrics: peak force 50 ms after the "
            "control-rate contact flag, and the foot centre's speed in stance).",
        ),
        Assumption(
            "A-mass", "M in eq. 21",
            f"{c.vmc.mass_model}: {total_mass(d.robot):.0f} kg",
            "M, unspecified; the text says leg inertia is ignored",
            "The whole robot is what the stance feet carry. Measured (mass-model experiment, 5 seeds): with the trunk's "
            "55 kg the proposed controller walks 0.364 against 0.377 m/s on flat ground and 0.361 against 0.371 m/s on "
            "uneven ground, no falls either way (the reproduction notes' 'sags to 0.09 m/s' did not reproduce here); "
            "baseline (ii) slows to 0.179 m/s on flat ground with 55 kg.",
        ),
        Assumption(
            "A-speed", "target speed v_xd",
            f"S_o / T_stance = {d.target_speed:.2f} m/s",
            "not given",
            "The only speed at which a foot that swings S_o forward relative to the hip gives a periodic trot.",
        ),
        Assumption(
            "A-height", "target height h_bd",
            f"{d.target_height} m (hip to foot centre)",
            "h = 0.6 m from the hip joint to the ground (Sec. 3.4)",
            "The foot point is the centre of the foot; the trunk centre stands a foot radius higher.",
        ),
        Assumption(
            "A-torque", "torque limit",
            f"{d.robot.torque_limit} N m per joint", "not given",
            "Well above the ~90 N m the proposed controller needs on flat ground; bounds baseline transients.",
        ),
        Assumption(
            "A-physics", "physics timestep and integrator",
            f"{d.physics.timestep * 1000:g} ms, {d.physics.integrator}, control every {d.physics.substeps} steps "
            f"({d.physics.control_hz:g} Hz)",
            "Webots, 200 Hz control; basic timestep not given",
            "The largest dt whose key metrics (speed, roll and pitch RMS, foot-centre speed in stance, fall) agree with dt/2 within 5 % "
            "for the proposed controller on flat and uneven ground (10 s, seed 0): 5 ms failed (slip 7.3 % off on "
            "flat), 2.5 ms agreed within 3.8 %. The baselines are chaotic: their single-run metrics differ by "
            "8-95 % between dt and dt/2 at every dt tried (2.5 down to 0.5 ms), so they are compared over seeds "
            "only. The control period must be a whole number of steps (checked). `repro bench` reruns the study. "
            "Rerun on the flat heightfield (A-contact) the study picks no timestep: speed, pitch RMS and foot-centre "
            "speed agree within 2 % at 2.5 ms, but roll RMS, about 0.0016 deg on perfectly flat ground, differs by "
            "70 % (0.0016 vs 0.0009 deg at 1.25 ms): a relative tolerance on a near-zero number. 2.5 ms is kept; "
            "on uneven ground every metric agrees within 3.8 % at 2.5 ms.",
        ),
        Assumption(
            "A-friction", "ground friction", f"{d.physics.friction} (sliding), condim {d.physics.condim}", "not given",
            "Webots' default contact has Coulomb friction 1; flat-trot also holds at 0.8.",
        ),
        Assumption(
            "A-state", "state estimation",
            "ideal: orientation and angular velocity from the simulator (IMU), joint angles and rates exact; "
            "trunk velocity from the simulator; optional Gaussian noise (noise.*)",
            "IMU gives acceleration and angular velocity; velocity estimation not described",
            "The paper does not describe an estimator; an ideal one isolates the controller.",
        ),
        Assumption(
            "A-kinematics", "kinematic conventions (eqs. 2, 6-10)",
            "c2, s2 in eqs. 8-9 from phi = arcsin(D) before eps and theta_h; D clipped to [-1, 1]; "
            "q_hip = eps theta_1, q_knee = theta_2 + theta_h - eps pi/2; z_hip = z_F - h",
            "eq. 6 then eqs. 8-9 with theta_2; text after eq. 2 prints h - z_F",
            "The only reading under which IK followed by FK is the identity (tests/test_kinematics.py).",
        ),
        Assumption(
            "A-signs", "sign conventions (eqs. 21, 22)",
            "pitch positive nose-down about +y (MuJoCo); tau = -J^T f with f the ground force on the robot",
            "tau = J^T f",
            "Taken literally (+J^T f) the stance legs push the trunk down and the robot collapses.",
        ),
        Assumption(
            "A-legs", "leg numbering", "0 LF, 1 RF, 2 LH, 3 RH; trot pairs (0, 3), (1, 2)",
            "Sec. 4.1 lists 2 as right hind and 3 as left hind",
            "Only with 2 = LH are the paper's trot pairs diagonal.",
        ),
        Assumption(
            "A-liftoff", "swing start",
            f"liftoff_blend = {d.swing.liftoff_blend}: the swing starts at the measured lift-off x and fades "
            "into eq. 4 along its own progress",
            "eq. 4 starts at -S_o/2",
            "The stance foot rarely ends exactly at -S_o/2; jumping to it costs a torque spike (117 vs 92 N m peak "
            "in the notes). Landing point and boundary velocities of eq. 4 are unchanged.",
        ),
        Assumption(
            "A-terrain-scale", "uneven terrain extent and grid",
            f"Webots UnevenTerrain defaults: {u.size_x:g} x {u.size_y:g} m, {u.x_dim} x {u.y_dim} points, "
            f"{u.octaves} octaves, flat start pad {u.flat_start} m; terrain seed = run seed",
            "UnevenTerrain PROTO, z dimension 0.2-0.3 m; extent and grid not given",
            "The paper names only the z dimension, so the proto's other defaults are the most faithful reading. "
            "Measured (repro.model.terrain, height 0.2 m, seeds 0-2): along the 20 s path the ground under "
            "a trot pair's two feet differs by 1.0-4.6 mm RMS at 50 m, 3.2-6.1 mm at 30 m, 4.2-7.5 mm at 20 m; a patch "
            "under 17 m no longer holds the 8 m walk. No extent that holds the walk gives the 'apparent difference of "
            "the height' of touchdown feet that Sec. 5 describes, so we keep the default and vary the extent in the "
            "terrain-scale experiment.",
        ),
        Assumption(
            "A-mu-range", "stop-time scale mu",
            f"{d.swing.mu} (paper), accepted range [0, 0.2]",
            "mu in (0, 0.2]",
            "mu = 0 is admitted because it is the composite cycloid of ref. [12], the paper's own reference point.",
        ),
        Assumption(
            "A-window", "statistics window",
            f"from {d.stats_start} s (one gait cycle) to the end or the fall", "not given",
            "Excludes the start-up transient from the first lift-off.",
        ),
        Assumption(
            "A-fall", "fall criterion",
            f"|roll| > {d.fall.max_roll_deg:g} deg, |pitch| > {d.fall.max_pitch_deg:g} deg, or trunk below "
            f"{d.fall.min_height} m above the ground",
            "'loses balance', not defined", "A tilt from which this robot does not recover in our runs.",
        ),
        Assumption(
            "A-contact", "contact model of flat ground",
            "a heightfield of zero amplitude on the uneven terrain's grid (terrain `flat`); MuJoCo's plane is "
            "terrain `plane`, used only by the contact-model ablation",
            "Webots (ODE) for both; flat and uneven ground differ only in shape there",
            "MuJoCo's plane and heightfield colliders give a cylinder foot different contacts (about 2 vs 3 points "
            "per stance foot, see the contact-model section); with the plane on flat ground only, a flat-vs-uneven "
            "comparison measured the contact model as much as the terrain.",
        ),
        Assumption(
            "A-contact-settings", "MuJoCo contact and solver settings",
            f"cone {d.physics.cone}, condim {d.physics.condim}, impratio {d.physics.impratio:g}, solref "
            f"{list(d.physics.solref)}, solimp {list(d.physics.solimp)} on every colliding geom, solver "
            f"{d.physics.solver} with {d.physics.iterations} iterations",
            "Webots (ODE): soft contacts with its own ERP/CFM, not given in the paper",
            "MuJoCo's defaults: nothing in the paper picks another value, and the Webots/ODE contact cannot be "
            "mapped to MuJoCo's parameters one to one. The physics-sensitivity experiment varies each one at a time "
            "(and the integrator, the timestep and the foot's geometry) and the report marks each headline verdict "
            "robust or setting-dependent.",
        ),
        Assumption(
            "A-armature", "joint armature (rotor inertia)",
            f"{d.robot.armature} kg m^2 on every hinge (MuJoCo's dof_armature; robot.armature)",
            "not given (Webots motors have none unless set)",
            "A small reflected rotor inertia, usual for geared joint motors. It matters under the randomized "
            "conditions: with 0, nominal runs (no drawn conditions) still trot, but drawn ones fall more often "
            "(measured in the report: physics-sensitivity's `armature 0.0` case and the engine section's "
            "MuJoCo-at-armature-0 column).",
        ),
        Assumption(
            "A-bullet", "the second engine (PyBullet, `physics.engine: bullet`)",
            "the run's compiled MuJoCo model as URDF (masses, inertial frames, inertias, joint frames, axes, limits, "
            "colliding geoms as implicit shapes); the same height grid (turned a quarter so that Bullet's cells "
            "split along MuJoCo's diagonal) and fallback plane; friction: the foot's, ground 1 (Bullet multiplies); "
            "no armature (robot.armature must be 0: Bullet has none); contact, solver and margins Bullet's "
            "defaults (rigid contacts, 50 iterations); the same timestep, control rate and gains",
            "Webots (ODE) only",
            "A second engine tells a property of the controller from one of MuJoCo's soft contacts. Nothing was "
            "tuned for Bullet: its defaults are its own contact model, as MuJoCo's are MuJoCo's. Without armature "
            "the joint block of the two models' mass matrices agrees to 1e-15 (tested to 1e-6, tests/test_bullet.py), "
            "so the engine section compares Bullet with MuJoCo at armature 0 and shows the claims table's armature "
            "beside them. Bullet's contacts are rigid where MuJoCo's are soft: measured in review (17 Dec), a held "
            "5 cm drop peaks at 1.5x MuJoCo's total foot force (1,935 against 1,287 N) and a nominal flat trot's "
            "touchdowns at 1.9x (330 against 174 N). A run's first row has no contacts on Bullet (it finds and "
            "solves them in its first step; MuJoCo's mj_forward at the initial state).",
        ),
        Assumption(
            "A-dispersion", "randomized conditions of a seed (`randomize: nominal`)",
            "friction x U(0.8, 1.2); trunk mass and each link's mass x N(1, 0.05) clipped to 0.9-1.1; trunk centre "
            "of mass shifted U(-2, 2) cm in x and y; each motor's strength x U(0.9, 1.1); control latency 0 or 1 "
            "physics step (U(0, 2.5 ms) rounded); initial roll/pitch/yaw N(0, 0.5 deg) clipped to 2 deg; initial "
            "velocity N(0, 0.05 m/s) in x and y; no sensor noise; no pushes (push-recovery only)",
            "one deterministic run per condition; the paper reports no spread",
            "Seeds must sample variation for intervals over seeds to mean anything: with only a 0.5 deg start tilt "
            "the trot settled into one limit cycle within a second. The ranges are ordinary model uncertainty of a "
            "robot like Table 1's (friction of a rubber-like foot, payload and mass estimates, motor constants). "
            "Latency stops at half a control period: a whole period (5 ms) made all three controllers fall "
            "(measured, see the latency section). No sensor noise: the paper names none, and noise runs on the "
            "2.5x slower Python step. Every controller draws the same conditions for a seed (paired comparisons).",
        ),
    ]


ASSUMPTIONS: list[Assumption] = _register()
