"""repro.model.libm: exp, pow, atan2 and asin through the C library, the same bits on CPUs with and without
AVX-512 (numpy's own SIMD versions differ there: see the module). References: Python's math, element by
element, and the scalar roll/pitch/yaw the control step uses."""

from __future__ import annotations

import math

import numpy as np

from repro.model import libm
from repro.sim.physics import quat_to_rpy, quat_to_rpy_array


def _bits(a: np.ndarray) -> bytes:
    return np.ascontiguousarray(a, dtype=np.float64).tobytes()


def test_each_function_is_the_c_library_s_element_by_element():
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.uniform(-1, 1, 2000), [0.0, -0.0, 1.0, -1.0, 5e-324, np.nan]])
    y = rng.uniform(-2, 2, x.size)
    d = np.abs(x)
    assert _bits(libm.arcsin(x)) == _bits(np.array([math.asin(v) for v in x]))
    assert _bits(libm.arctan2(y, x)) == _bits(np.array([math.atan2(a, b) for a, b in zip(y, x)]))
    assert _bits(libm.exp(-30 * d)) == _bits(np.array([math.exp(v) for v in -30 * d]))


def test_shapes_broadcast_as_numpy_s():
    col, row = np.linspace(0, 1, 5)[:, None], np.linspace(-1, 1, 7)[None, :]
    assert libm.arctan2(col, row).shape == (5, 7) and libm.quintic_falloff(col).shape == (5, 1)
    assert libm.exp(np.zeros((0, 3))).shape == (0, 3)


def test_roll_pitch_yaw_of_rows_are_the_control_step_s():
    """The timeseries' angles (rows) against the scalar conversion the control step and fall check use."""
    rng = np.random.default_rng(4)
    q = rng.normal(size=(500, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    rows = quat_to_rpy_array(q)
    assert _bits(rows) == _bits(np.array([quat_to_rpy(r) for r in q]))


def test_the_terrain_falloff_is_the_polynomial_of_the_c_library_s_powers():
    """One pass per value against the array expression it replaces, with libm's powers."""
    d = np.concatenate([np.random.default_rng(6).uniform(0, 1, 3000), [0.0, 1.0, 0.5, 5e-324]])
    def power(p):  # the C library's pow, element by element
        return np.array([math.pow(v, p) for v in d])

    want = 1 - 6 * power(5) + 15 * power(4) - 10 * power(3)
    assert _bits(libm.quintic_falloff(d)) == _bits(want)
    assert libm.quintic_falloff(d.reshape(-1, 1)).shape == (d.size, 1)


def test_the_c_falloff_is_the_python_one():
    """_native.falloff (what a run's terrain uses, set by repro.sim.models) against the Python pass, bit for
    bit: both call the C library's pow (the exponents reach C at run time: no product in place of pow)."""
    import repro.sim.models  # noqa: F401  (sets libm.FAST_FALLOFF)
    from repro.sim.native_loop import _falloff

    assert libm.FAST_FALLOFF is _falloff
    d = np.concatenate([np.random.default_rng(7).uniform(0, 1, 5000), [0.0, -0.0, 1.0, 0.5, 5e-324, np.nan]])
    assert _bits(_falloff(d)) == _bits(np.array([libm._quintic_falloff(v) for v in d]))
    assert _falloff(d[:10].reshape(2, 5)).shape == (2, 5)
