"""The episode loop in C (repro/control/_native.c `run`, `replay`), calling libmujoco's own functions.

The Python loop of repro/sim/episode.py stays the reference; this one runs the same control periods
in the same order where the C control step runs (backend native) on MuJoCo, and hands a step back to
Python where the C step does (`LOOP_PYTHON`). It calls `mj_step` and `mj_kinematics` of the library
the `mujoco` bindings load (the same file, so the same process-wide library), by address.

What the bindings add around a call and this keeps: an `mju_error` raises `mujoco.FatalError` with
MuJoCo's message (the C side installs an error handler for the length of the call and restores it);
warnings go through MuJoCo's default handler in both, as with the bindings. Like the bindings around
mj_step, it releases the GIL for the whole loop: work queued beside the physics (repro.overlap) starts
then, on another thread.

tests/test_native.py runs whole episodes on both loops, bit for bit.
"""

from __future__ import annotations

import ctypes
import glob
import os
from functools import lru_cache
from typing import Any

import mujoco
import numpy as np

from repro import native_table as table
from repro import overlap

DONE, FELL, PYTHON, DIVERGED, ERROR = (table.LOOP_CODES[k] for k in
                                       ("LOOP_DONE", "LOOP_FELL", "LOOP_PYTHON", "LOOP_DIVERGED", "LOOP_ERROR"))  # fmt: skip
LIBRARY_PATTERNS = ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll")


def _bindings_library() -> str | None:
    """The libmujoco this process has loaded (the bindings' own; Linux: /proc/self/maps), else the one
    file beside the bindings, else None."""
    try:
        with open("/proc/self/maps") as fh:
            mapped = {line.split(None, 5)[5].strip() for line in fh if "libmujoco" in line and len(line.split(None, 5)) == 6}
        if len(mapped) == 1:
            return mapped.pop()
    except OSError:
        pass
    folder = os.path.dirname(mujoco.__file__)
    paths = sorted(p for pattern in LIBRARY_PATTERNS for p in glob.glob(os.path.join(folder, pattern)))
    return paths[0] if len(paths) == 1 else None


@lru_cache(maxsize=1)
def mujoco_functions() -> tuple[dict[str, int] | None, str]:
    """Addresses of mj_step, mj_kinematics and mju_user_error in the bindings' libmujoco, or None and why not
    (then the Python loop runs). The library must be the one loaded and report the bindings' version."""
    path = _bindings_library()
    if path is None:
        return None, f"cannot tell which MuJoCo library the bindings in {os.path.dirname(mujoco.__file__)} use"
    try:
        lib = ctypes.CDLL(path)
        lib.mj_versionString.restype = ctypes.c_char_p
        if lib.mj_versionString().decode() != mujoco.mj_versionString():
            return None, f"{path} is MuJoCo {lib.mj_versionString().decode()}, the bindings {mujoco.mj_versionString()}"
        addresses = {
            "mj_step": ctypes.cast(lib.mj_step, ctypes.c_void_p).value,
            "mj_kinematics": ctypes.cast(lib.mj_kinematics, ctypes.c_void_p).value,
            "user_error": ctypes.addressof(ctypes.c_void_p.in_dll(lib, "mju_user_error")),
        }
    except (OSError, AttributeError, ValueError) as exc:
        return None, f"cannot use {path}: {exc}"
    return addresses, ""


def applies(step: Any, engine: Any, m: mujoco.MjModel) -> bool:
    """Whether the C loop runs this episode: the C step, MuJoCo's own mj_step as the engine's step, the
    library found, at most MAX_NU actuators."""
    return (getattr(step, "backend", None) == "native" and engine.step is mujoco.mj_step
            and m.nu <= table.MAX_NU and mujoco_functions()[0] is not None)  # fmt: skip


class NativeLoop:
    """Control periods k0..k1-1 of one episode in C (see run_episode for what a period does)."""

    def __init__(self, step: Any, m: mujoco.MjModel, d: mujoco.MjData, substeps: int, inner_rows: np.ndarray,
                 inner: int, switch: int, late: int, pushes: np.ndarray | None, trunk_force: np.ndarray,
                 frame_body: int) -> None:  # fmt: skip
        from repro.sim.steppers import _native

        functions, why = mujoco_functions()
        assert functions is not None, why
        rows = step.log.buffer.shape[0]  # the C side checks k against the log's rows: every buffer has them
        assert inner_rows.flags.c_contiguous and inner_rows.dtype == np.float64
        assert inner_rows.shape == (rows, inner, m.nsensordata), (inner_rows.shape, rows, inner)
        assert trunk_force.flags.c_contiguous and trunk_force.shape == (3,)
        assert m.nu <= table.MAX_NU  # applies(): the Python loop runs otherwise
        if pushes is not None:
            pushes = np.ascontiguousarray(pushes, dtype=np.float64)
            assert pushes.shape == (rows, 3), pushes.shape
        self._native, self._ctx, self._m = _native, step.ctx, m
        # each row's site positions and the frame of `frame_body`, (rows, 3 nsite + 9), as the period's first
        # mj_step posed them (captured[k] = 1), where that is the logged state's kinematics (captures())
        self.kinematics, self.captured = np.empty((rows, 3 * m.nsite + 9)), np.zeros(rows, dtype=np.intc)
        self._frame_body, self._capturing = frame_body, captures(m)
        frame_xmat = d.xmat[frame_body]
        self._keep = (step, m, d, inner_rows, pushes, trunk_force, frame_xmat)  # the C side holds their addresses
        params = {
            **functions, "model": m._address, "data": d._address, "substeps": substeps,
            "inner": inner, "switch_at": switch, "late": int(bool(late)), "nu": m.nu,
            "inner_rows": inner_rows.ctypes.data, "pushes": 0 if pushes is None else pushes.ctypes.data,
            "trunk_force": trunk_force.ctypes.data,
            "kinematics": self.kinematics.ctypes.data if self._capturing else 0, "captured": self.captured.ctypes.data,
            "site_xpos": d.site_xpos.ctypes.data, "nsite": m.nsite, "frame_xmat": frame_xmat.ctypes.data,
        }  # fmt: skip
        if set(params) != table.LOOP_NAMES:
            raise AssertionError(f"loop parameters differ from native_table.LOOP_FIELDS: {sorted(set(params) ^ table.LOOP_NAMES)}")
        self._loop = _native.loop_create(params)

    def run(self, k0: int, k1: int) -> tuple[int, int, float]:
        """(the step it ended at, DONE | FELL | PYTHON | DIVERGED, seconds in the physics steps).
        DONE ends at k1; the others at the step that fell, diverged, or needs the Python step."""
        overlap.physics_starting()  # the C call below lets other threads run
        k, code, seconds, error = self._native.run(self._ctx, self._loop, k0, k1)
        if code == ERROR:
            raise mujoco.FatalError(error)
        if code == DIVERGED:  # MuJoCo may have reset the state inside a step: its kinematics are not the log's
            self._capturing = False
        return k, code, seconds

    def replay(self, log_rows: int, d: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """timeseries_arrays' kinematics: (rows x nsite x 3 site positions, rows x 9 frame of the frame body) of
        each of the log's first rows: as the loop captured them, and through mj_kinematics on `d` (a data of
        the same model) for the rows it did not (a fall's last row, the steps the Python step ran; every row
        after a divergence or where the loop does not capture)."""
        m, out = self._m, self.kinematics
        captured = self.captured.ctypes.data if self._capturing else 0
        xmat = d.xmat[self._frame_body]
        error = self._native.replay(self._ctx, self._loop, log_rows, d._address, d.qpos.ctypes.data,
                                    d.site_xpos.ctypes.data, m.nsite, xmat.ctypes.data, out.ctypes.data,
                                    captured)  # fmt: skip
        if error is not None:
            raise mujoco.FatalError(error)
        return out[:log_rows, : 3 * m.nsite].reshape(log_rows, m.nsite, 3), out[:log_rows, 3 * m.nsite :]


# Integrators whose mj_step poses the model once, at the state it starts from (mj_forward), and then only
# integrates: after a period's first step, site_xpos and xmat are the logged state's kinematics. RK4 poses
# it at its intermediate stages; MuJoCo's sleeping bodies skip their kinematics; a model with mocap bodies
# is replayed on a data of its own (timeseries_arrays).
_POSED_ONCE = (mujoco.mjtIntegrator.mjINT_EULER, mujoco.mjtIntegrator.mjINT_IMPLICIT, mujoco.mjtIntegrator.mjINT_IMPLICITFAST)


def captures(m: mujoco.MjModel) -> bool:
    """Whether the C loop captures each row's kinematics in this model (else every row is replayed)."""
    return (m.opt.integrator in _POSED_ONCE and m.nmocap == 0
            and not m.opt.enableflags & mujoco.mjtEnableBit.mjENBL_SLEEP)  # fmt: skip


def heights_at(terrain: Any, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """`terrain.heights_at(x, y)`, in C where the extension is built (_native.heights: the same arithmetic
    as terrain._triangulated, tests/test_native_kernels.py), for the tables' ground heights and normals."""
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    _native, h = _native_grid(terrain)
    if _native is None or x.shape != y.shape:
        return terrain.heights_at(x, y)
    x, y = np.ascontiguousarray(x), np.ascontiguousarray(y)
    out = np.empty(x.shape)
    _native.heights(h.ctypes.data, h.shape[0], h.shape[1], float(terrain.size_x), float(terrain.size_y),
                    float(terrain.plane_height), x.ctypes.data, y.ctypes.data, out.ctypes.data, x.size)  # fmt: skip
    return out


def _falloff(dist: np.ndarray) -> np.ndarray:
    """libm.quintic_falloff in C (_native.falloff: its operations, the C library's pow)."""
    from repro.sim.steppers import _native

    d = np.ascontiguousarray(dist, dtype=np.float64)
    out = np.empty(d.shape)
    _native.falloff(d.ctypes.data, d.size, 5.0, 4.0, 3.0, out.ctypes.data)
    return out


def use_native_falloff() -> None:
    """The terrain's falloff in C from now on, where the extension is built (bit for bit the Python one's)."""
    from repro.model import libm
    from repro.sim.steppers import _native

    if _native is not None and hasattr(_native, "falloff"):
        libm.FAST_FALLOFF = _falloff


def rpy_rows(qpos: np.ndarray, offset: int = 3) -> np.ndarray:
    """physics.quat_to_rpy_array(qpos[:, offset:offset + 4]), in C where the extension is built (_native.rpy_rows:
    the same operations and the C library's atan2 and asin, ~10x faster than them through Python's math)."""
    from repro.sim.physics import quat_to_rpy_array
    from repro.sim.steppers import _native

    # rows of any stride (the episode's qpos is a column range of its log's rows)
    if _native is None or qpos.ndim != 2 or qpos.dtype != np.float64 or not _rows(qpos) or qpos.shape[1] < offset + 4:
        return quat_to_rpy_array(qpos[:, offset : offset + 4])
    out = np.empty((len(qpos), 3))
    _native.rpy_rows(qpos.ctypes.data, qpos.strides[0] // 8, offset, len(qpos), out.ctypes.data)
    return out


def foot_hip(sites: np.ndarray, feet: Any, qpos: np.ndarray, frames: np.ndarray, hip: np.ndarray) -> np.ndarray:
    """The feet in the hip frames, (n, 4, 3): timeseries.in_trunk_axes(sites[:, feet] - qpos[:, None, 0:3],
    frames as (n, 3, 3)) - hip[None], in C where the extension is built (_native.foot_hip: the same operations
    in the same order, tests/test_native_kernels.py), reading the sites (n, nsite, 3), the rows of qpos and
    the frames (n, 9) in place, rows of any stride (the loop's captures, the log's columns)."""
    from repro.sim.steppers import _native
    from repro.sim.timeseries import in_trunk_axes

    n = len(qpos)
    feet = np.ascontiguousarray(feet, dtype=np.int64)
    hip = np.ascontiguousarray(hip, dtype=np.float64)
    if (_native is None or not all(a.dtype == np.float64 and len(a) == n and _rows(a) for a in (sites, qpos, frames))
            or sites.ndim != 3 or sites.shape[2] != 3 or frames.shape[1:] != (9,)
            or qpos.ndim != 2 or qpos.shape[1] < 3 or feet.shape != (4,) or hip.shape != (4, 3)):  # fmt: skip
        out = in_trunk_axes(sites[:, feet] - qpos[:, None, 0:3], frames.reshape(n, 3, 3))
        out -= hip[None]
        return out
    out = np.empty((n, 4, 3))
    _native.foot_hip(sites.ctypes.data, sites.strides[0] // 8, sites.shape[1], feet.ctypes.data, qpos.ctypes.data,
                     qpos.strides[0] // 8, frames.ctypes.data, frames.strides[0] // 8, hip.ctypes.data, n,
                     out.ctypes.data)  # fmt: skip
    return out


def _rows(a: np.ndarray) -> bool:
    """Rows C can read at a stride: each row's doubles adjacent (the last axis, then the next ones, packed),
    rows a whole number of doubles apart and not overlapping."""
    if a.ndim < 2 or a.strides[-1] != 8:
        return False
    row = a.itemsize * int(np.prod(a.shape[1:]))
    inner = all(a.strides[i] == a.strides[i + 1] * a.shape[i + 1] for i in range(1, a.ndim - 1))
    return inner and a.strides[0] % 8 == 0 and a.strides[0] >= row


def _native_grid(terrain: Any):
    """(_native, heights) where C computes this ground's heights as heights_at does, else (None, None)."""
    from repro.model.terrain import TerrainSurface
    from repro.sim.steppers import _native

    if _native is None or terrain.heights is None or type(terrain).heights_at is not TerrainSurface.heights_at:
        return None, None
    return _native, np.ascontiguousarray(terrain.heights, dtype=np.float64)


def contact_table(control_sensordata: np.ndarray, clog: Any, ids: Any, terrain: Any, timestep: float,
                  slope_step: float) -> np.ndarray | None:  # fmt: skip
    """contacts.contact_arrays' (columns, rows) array of an episode in C (_native.contact_table: its operations
    in its order, tests/test_native_kernels.py), read from the control log's sensordata (a strided view of
    its rows), the contact log's inner rows and tail; None where C does not apply (no extension, a ground
    whose heights C does not compute)."""
    _native, h = _native_grid(terrain)
    if _native is None or clog.tail is None:
        return None
    ctl = control_sensordata
    if ctl.dtype != np.float64 or ctl.ndim != 2 or ctl.strides[1] != 8 or ctl.strides[0] % 8:
        return None
    inner = np.ascontiguousarray(clog.buffer, dtype=np.float64)
    tail = np.ascontiguousarray(clog.tail, dtype=np.float64)
    nsensor = ctl.shape[1]
    if (inner.shape[1:] != (clog.inner, nsensor) or inner.shape[0] < clog.periods or tail.shape != (nsensor,)
            or len(ctl) < clog.periods):  # fmt: skip
        return None
    adr = np.ascontiguousarray(np.concatenate([ids.contact_sensors, ids.foot_pos_sensors, ids.foot_linvel_sensors,
                                               ids.foot_angvel_sensors]), dtype=np.int64)  # fmt: skip
    if adr.shape != (16,):
        return None
    from repro.sim.contacts import COLUMNS

    n = clog.periods * (clog.inner + 1)
    out = np.empty((len(COLUMNS), n))
    _native.contact_table(ctl.ctypes.data, ctl.strides[0] // 8, len(ctl), inner.ctypes.data, clog.inner,
                          tail.ctypes.data, clog.periods, nsensor, adr.ctypes.data, h.ctypes.data, h.shape[0],
                          h.shape[1], float(terrain.size_x), float(terrain.size_y), float(terrain.plane_height),
                          float(timestep), float(slope_step), out.ctypes.data)  # fmt: skip
    return out


def corner_sums(tx: Any, ty: Any, perm: np.ndarray, dirs: np.ndarray) -> np.ndarray | None:
    """terrain._noise's corner sums on a grid in C (_native.corner_sums: the array version's operations in
    its order on the axis terms numpy computed, tests/test_native_kernels.py), for the uneven ground's noise a
    run computes for its seed; None where the extension is not built or an index would leave the permutation
    (the array version then runs, and raises)."""
    from repro.sim.steppers import _native

    if _native is None:
        return None
    (xr, xp, xh), (yr, yp, yh) = ([np.ascontiguousarray(a, dtype=t) for a, t in zip(terms, (np.float64, np.float64, np.int64))]
                                  for terms in (tx, ty))  # fmt: skip
    perm, dirs = np.ascontiguousarray(perm, dtype=np.int64), np.ascontiguousarray(dirs, dtype=np.float64)
    n, m = xr.shape[-1], yr.shape[-1]
    if perm.shape != (512,) or dirs.shape != (256, 2) or any(a.shape != (2, n) for a in (xr, xp, xh)) or any(
            a.shape != (2, m) for a in (yr, yp, yh)):  # fmt: skip
        return None
    out = np.empty((n, m))
    ok = _native.corner_sums(perm.ctypes.data, dirs.ctypes.data, xr.ctypes.data, xp.ctypes.data, xh.ctypes.data,
                             yr.ctypes.data, yp.ctypes.data, yh.ctypes.data, n, m, out.ctypes.data)  # fmt: skip
    return out if ok else None
