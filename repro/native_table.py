"""The one table of what the C control step (repro/control/_native.c) reads, and the constants both
languages use.

From it: setup.py generates the C header (`header()`: the `Ctx` struct, the constants, and the parser
that fills `Ctx` from a dict) at build time; repro/sim/steppers.py checks that the dict it passes has
exactly these names; the built extension carries `source_hash()` (the C source, this header and the
compiler flags), and the Python side refuses an extension whose hash is not the one of the sources
beside it (a stale build). `python -m repro.native_table` prints the header.

Standard library only: setup.py loads this file by path in an isolated build (no numpy, no repro).
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import NamedTuple

# ---- constants of the Python reference that the C step also uses (one definition) ----
G = 9.81  # gravity [m/s^2] (vmc.gravity_term, eq. 21)
DAMPING = 1e-3  # damped least squares of the velocity feed-forward (kinematics.damped_inverse_velocity)
SINGULAR_TOL = 1e-6  # |det Q| at or below which eq. 16 is solved by least squares (vmc.solve_pair)
EPS = (1.0, 1.0, -1.0, -1.0)  # eq. 10: +1 front, -1 hind (repro.control.gait.EPS)
CONSTANTS = {"REPRO_G": G, "REPRO_DAMPING": DAMPING, "REPRO_SINGULAR_TOL": SINGULAR_TOL, "REPRO_PI": math.pi}

# ---- codes and kinds ----
STEP_CODES = {"STEP_OK": 0, "STEP_FELL": 1, "STEP_PYTHON": 2}  # what step() returns
SWING_KINDS = {"SWING_CYCLOID": 0, "SWING_FIXED": 1}
STANCE_KINDS = {"STANCE_VMC": 0, "STANCE_PLANNED": 1}
MAX_UNSTABLE = 8  # room for MuJoCo's unstable-simulation warning codes

# No fused multiply-add and no fast-math: the C step must round exactly as the Python reference.
STRICT_FP = {"msvc": ["/O2", "/fp:precise"], "unix": ["-O2", "-ffp-contract=off", "-fno-fast-math", "-std=c11"]}


class Field(NamedTuple):
    name: str
    ctype: str  # "double", "long", "int", "double*", "int*", "void*" (pointers are passed as ints)
    length: int  # 1: a scalar; n: an array of exactly n values
    source: str  # where the Python side takes it from
    default: float | None = None  # policy parameters: the value when that policy is not the one running


FIELDS: tuple[Field, ...] = (
    # MuJoCo arrays (owned by mjData, kept alive by the Python wrapper) and the buffers
    Field("qpos", "double*", 1, "mjData.qpos"),
    Field("qvel", "double*", 1, "mjData.qvel"),
    Field("sensordata", "double*", 1, "mjData.sensordata"),
    Field("ctrl", "double*", 1, "mjData.ctrl"),
    Field("log", "double*", 1, "StepLog.buffer (n_rows x row)"),
    Field("state", "double*", 1, "CycloidSwing.liftoff_offset[4], was_swing[4]"),
    Field("heights", "double*", 1, "TerrainSurface.heights (nrow x ncol)"),
    Field("warning_number", "int*", 1, "&mjData.warning[0].number"),
    Field("warning_stride", "long", 1, "mjData.warning stride, in ints"),
    Field("unstable", "int", MAX_UNSTABLE, "steppers.UNSTABLE, padded with -1"),
    Field("n_unstable", "int", 1, "len(steppers.UNSTABLE)"),
    Field("nq", "long", 1, "mjModel.nq"),
    Field("nv", "long", 1, "mjModel.nv"),
    Field("nsensor", "long", 1, "mjModel.nsensordata"),
    Field("row", "long", 1, "StepLog.buffer.shape[1] (nq + nv + nsensor + timeseries.N_CONTROL)"),
    Field("n_rows", "long", 1, "StepLog.buffer.shape[0]"),
    Field("qpos_idx", "long", 8, "physics.ids.qpos"),
    Field("dof_idx", "long", 8, "physics.ids.dof"),
    # timing and gait
    Field("dt_ctrl", "double", 1, "physics.substeps * physics.timestep"),
    Field("cycle", "double", 1, "GaitScheduler.cycle"),
    Field("swing_fraction", "double", 1, "GaitScheduler.swing_fraction"),
    Field("offsets", "double", 4, "GaitScheduler.offsets"),
    # leg
    Field("l1", "double", 1, "Leg.l1"),
    Field("l2", "double", 1, "Leg.l2"),
    Field("hip_height", "double", 1, "Leg.hip_height"),
    Field("theta_h", "double", 4, "Leg.theta_h"),
    Field("hips", "double", 12, "Leg.hips, flat (x, y, z) per leg"),
    # swing policy
    Field("swing_kind", "int", 1, "steppers.NATIVE_SWING"),
    Field("blend", "int", 1, "CycloidSwing.blend", 0),
    Field("so", "double", 1, "CycloidSwing.so | PlannedStance.so", 0.0),
    Field("ho", "double", 1, "CycloidSwing.ho", 0.0),
    Field("ty", "double", 1, "CycloidSwing.ty", 1.0),
    Field("mu", "double", 1, "CycloidSwing.mu", 0.0),
    Field("swing_kp", "double", 1, "CycloidSwing.kp | FixedSwing.kp", 0.0),
    Field("swing_kd", "double", 1, "CycloidSwing.kd | FixedSwing.kd", 0.0),
    Field("fixed_foot", "double", 2, "FixedSwing.foot", 0.0),
    Field("fixed_q", "double", 8, "FixedSwing.q_des, flat", 0.0),
    # stance policy
    Field("stance_kind", "int", 1, "steppers.NATIVE_STANCE"),
    Field("k_vx", "double", 1, "VirtualModelStance.gains.k_vx", 0.0),
    Field("k_h", "double", 1, "VirtualModelStance.gains.k_h", 0.0),
    Field("k_vz", "double", 1, "VirtualModelStance.gains.k_vz", 0.0),
    Field("k_phi_x", "double", 1, "VirtualModelStance.gains.k_phi_x", 0.0),
    Field("k_omega_x", "double", 1, "VirtualModelStance.gains.k_omega_x", 0.0),
    Field("k_psi_y", "double", 1, "VirtualModelStance.gains.k_psi_y", 0.0),
    Field("k_omega_y", "double", 1, "VirtualModelStance.gains.k_omega_y", 0.0),
    Field("k_omega_z", "double", 1, "VirtualModelStance.gains.k_omega_z", 0.0),
    Field("mass", "double", 1, "VirtualModelStance.mass", 0.0),
    Field("v_xd", "double", 1, "VirtualModelStance.v_xd", 0.0),
    Field("h_d", "double", 1, "VirtualModelStance.h_d", 0.0),
    Field("t_st", "double", 1, "PlannedStance.t_st", 1.0),
    Field("stance_kp", "double", 1, "PlannedStance.kp", 0.0),
    Field("stance_kd", "double", 1, "PlannedStance.kd", 0.0),
    # fall test and terrain
    Field("max_roll", "double", 1, "FallTest.max_roll"),
    Field("max_pitch", "double", 1, "FallTest.max_pitch"),
    Field("min_height", "double", 1, "FallTest.min_height"),
    Field("plane_height", "double", 1, "TerrainSurface.plane_height"),
    Field("size_x", "double", 1, "TerrainSurface.size_x (0: flat)"),
    Field("size_y", "double", 1, "TerrainSurface.size_y (0: flat)"),
    Field("nrow", "long", 1, "TerrainSurface.heights.shape[0] (0: flat)"),
    Field("ncol", "long", 1, "TerrainSurface.heights.shape[1] (0: flat)"),
)
NAMES = frozenset(f.name for f in FIELDS)

# What the episode loop in C (_native.run) reads besides the step's Ctx: the physics steps of a control
# period as repro/sim/episode.py's Python loop does them, with libmujoco's own functions.
LOOP_FIELDS: tuple[Field, ...] = (
    Field("mj_step", "void*", 1, "libmujoco's mj_step (repro.sim.native_loop)"),
    Field("mj_kinematics", "void*", 1, "libmujoco's mj_kinematics (replaying the log)"),
    Field("user_error", "void*", 1, "&mju_user_error, libmujoco's error handler"),
    Field("model", "void*", 1, "MjModel._address"),
    Field("data", "void*", 1, "MjData._address"),
    Field("substeps", "long", 1, "physics.substeps"),
    Field("inner", "long", 1, "ContactLog.inner (substeps - 1)"),
    Field("switch_at", "long", 1, "the substep at which a late command acts (-1: no latency)"),
    Field("late", "int", 1, "conditions.latency_steps > 0"),
    Field("nu", "long", 1, "mjModel.nu"),
    Field("inner_rows", "double*", 1, "ContactLog.buffer (n_rows x inner x nsensor)"),
    Field("pushes", "double*", 1, "conditions.push_forces (n_rows x 3); 0: no pushes"),
    Field("trunk_force", "double*", 1, "mjData.xfrc_applied[trunk, 0:3]"),
    # each row's kinematics as its period's first mj_step computed them (the state it logged: mj_step's
    # mj_forward runs on the state before it integrates), so the timeseries need no replay of that row
    Field("kinematics", "double*", 1, "NativeLoop.kinematics (n_rows x (3 nsite + 9)); 0: not captured"),
    Field("captured", "int*", 1, "NativeLoop.captured (n_rows): 1 where the row's kinematics were captured"),
    Field("site_xpos", "double*", 1, "mjData.site_xpos"),
    Field("nsite", "long", 1, "mjModel.nsite"),
    Field("frame_xmat", "double*", 1, "mjData.xmat[trunk]"),
)
LOOP_NAMES = frozenset(f.name for f in LOOP_FIELDS)
MAX_NU = 16  # room for the loop's copies of ctrl
LOOP_CODES = {"LOOP_DONE": 0, "LOOP_FELL": 1, "LOOP_PYTHON": 2, "LOOP_DIVERGED": 3, "LOOP_ERROR": 4}
POLICY_DEFAULTS = {f.name: (f.default if f.length == 1 else [f.default] * f.length) for f in FIELDS if f.default is not None}

HEADER_NAME = "_native_table.h"
SOURCE = Path(__file__).parent / "control" / "_native.c"


def _c_literal(x: float) -> str:
    return repr(float(x))  # the shortest repr reads back to the same double in C as in Python


def _declaration(f: Field) -> str:
    if f.ctype.endswith("*"):
        return f"    {f.ctype[:-1]} *{f.name}; /* {f.source} */"
    dim = f"[{f.length}]" if f.length > 1 else ""
    return f"    {f.ctype} {f.name}{dim}; /* {f.source} */"


def _parse(f: Field) -> str:
    key, dst = f'"{f.name}"', f"c->{f.name}"
    if f.ctype.endswith("*"):
        return f"    if (get_ptr(d, {key}, (void **)&{dst})) return -1;"
    if f.ctype == "double":
        return f"    if (get_doubles(d, {key}, {dst if f.length > 1 else '&' + dst}, {f.length})) return -1;"
    # integers travel as Python numbers read through a double (exact below 2^53)
    if f.length == 1:
        return f"    {{ double t; if (get_doubles(d, {key}, &t, 1)) return -1; {dst} = ({f.ctype})t; }}"
    return (f"    {{ double t[{f.length}]; if (get_doubles(d, {key}, t, {f.length})) return -1;"
            f" for (int i = 0; i < {f.length}; i++) {dst}[i] = ({f.ctype})t[i]; }}")  # fmt: skip


def _struct(name: str, parser: str, fields: tuple[Field, ...]) -> list[str]:
    """A struct of the fields and its parser from a dict (get_ptr/get_doubles come from _native.c)."""
    return ["typedef struct {", *map(_declaration, fields), f"}} {name};", "",
            f"/* Fill c from the dict d: exactly the table's names. */",
            f"static int {parser}(PyObject *d, {name} *c) {{",
            f"    if (PyDict_Size(d) != {len(fields)}) {{",
            f'        PyErr_Format(PyExc_ValueError, "native {name}: %zd parameters given, the table has {len(fields)}",'
            " PyDict_Size(d));",
            "        return -1;", "    }", *map(_parse, fields), "    return 0;", "}", ""]  # fmt: skip


def header() -> str:
    """The generated C header: constants, codes, the Ctx and Loop structs and their parsers."""
    lines = ["/* Generated from repro/native_table.py at build time: do not edit. */",
             "#ifndef REPRO_NATIVE_TABLE_H", "#define REPRO_NATIVE_TABLE_H", ""]  # fmt: skip
    lines += [f"#define {k} {_c_literal(v)}" for k, v in CONSTANTS.items()]
    lines.append(f"static const double EPS[4] = {{{', '.join(_c_literal(e) for e in EPS)}}};")
    lines.append(f"#define MAX_UNSTABLE {MAX_UNSTABLE}")
    lines.append(f"#define MAX_NU {MAX_NU}")
    for table in (STEP_CODES, SWING_KINDS, STANCE_KINDS, LOOP_CODES):
        lines.append("enum { " + ", ".join(f"{k} = {v}" for k, v in table.items()) + " };")
    lines += ["", *_struct("Ctx", "parse_params", FIELDS), *_struct("Loop", "parse_loop", LOOP_FIELDS), "#endif", ""]
    return "\n".join(lines)


def source_hash(source: Path | None = None) -> str:
    """What the extension is built from: the C source, the generated header and the compiler flags."""
    h = hashlib.sha256()
    for part in ((source or SOURCE).read_bytes(), header().encode(), json.dumps(STRICT_FP, sort_keys=True).encode()):
        h.update(hashlib.sha256(part).digest())
    return h.hexdigest()[:16]


def write_header(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / HEADER_NAME
    path.write_text(header())
    return path


if __name__ == "__main__":
    print(header(), end="")
