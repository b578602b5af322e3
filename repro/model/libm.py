"""exp, atan2, asin and the terrain falloff's pow over float64 arrays through the C library's functions (Python's
math), not numpy's.

numpy computes these (and log) with its own SIMD code where the CPU has AVX-512 (its X86_V4 / AVX512_ICL
dispatch, e.g. this AMD EPYC machine of 21 Dec) and with the C library's functions elsewhere, and the two
differ in the last bits: the stores, the report and tests/test_speed_identity.py's golden runs were made on
machines without AVX-512. Through the C library, a run's numbers are the same on either (measured: with
numpy's own functions the golden runs on uneven ground differ everywhere, their terrain's falloff being
`dist ** 5`, and on flat ground in roll, pitch and yaw; with these, or with numpy's AVX-512 dispatch turned
off by NPY_DISABLE_CPU_FEATURES, all 17 pass). sin, cos, sqrt, the sums, einsum and dot gave the same bits
with and without AVX-512 (compared on 200,000 random arguments; so did a reviewer's probe of degrees,
radians, hypot, norm, cross, median and the random draws). The C control step calls the C library already.

Unlike numpy, math raises where the result is not finite (exp(800), pow(0, -1), pow(-1, 0.5)): the callers'
arguments keep them finite (the falloff's distances are in [0, 1], the Gaussian's exponents <= 0, asin's
argument clipped to [-1, 1]). A 0-d input gives a 0-d array."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np


def _each(f, *arrays: np.ndarray) -> np.ndarray:
    args = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in arrays))
    out = np.fromiter(map(f, *(a.ravel().tolist() for a in args)), dtype=np.float64, count=args[0].size)
    return out.reshape(args[0].shape)


def exp(x: np.ndarray) -> np.ndarray:
    return _each(math.exp, x)


def _quintic_falloff(d: float) -> float:
    return 1 - 6 * math.pow(d, 5) + 15 * math.pow(d, 4) - 10 * math.pow(d, 3)


# A faster twin of quintic_falloff, (contiguous float64 dist) -> the same array, set by a layer above where
# the extension is built (repro.sim.native_loop: _native.falloff, the same operations in C with the same pow)
FAST_FALLOFF: Callable[[np.ndarray], np.ndarray] | None = None


def quintic_falloff(dist: np.ndarray) -> np.ndarray:
    """1 - 6 d**5 + 15 d**4 - 10 d**3 element by element, numpy's operations in numpy's order (a float's
    arithmetic is the same in Python and numpy) with the C library's pow; in C where built (FAST_FALLOFF)."""
    if FAST_FALLOFF is not None and isinstance(dist, np.ndarray) and dist.dtype == np.float64:
        return FAST_FALLOFF(dist)
    return _each(_quintic_falloff, dist)


def arctan2(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    return _each(math.atan2, y, x)


def arcsin(x: np.ndarray) -> np.ndarray:
    return _each(math.asin, x)
