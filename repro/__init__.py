"""repro: reproduction of Sun, 'A Combined Cycloid Foot Trajectory and Virtual Model Control for Quadruped Robots'."""

__version__ = "0.1.0"

import os as _os

# Offscreen rendering without a display (EGL works on CPU-only machines); set before dm_control loads.
_os.environ.setdefault("MUJOCO_GL", "egl")


def _haswell_capable() -> bool:
    """x86-64 with AVX2 and FMA (Linux's /proc/cpuinfo): where OpenBLAS's Haswell kernels run."""
    if _os.uname().machine != "x86_64":
        return False
    try:
        with open("/proc/cpuinfo") as f:
            flags = next((line.split(":", 1)[1].split() for line in f if line.startswith("flags")), [])
    except OSError:
        return False
    return "avx2" in flags and "fma" in flags


def _pin_blas_kernel() -> None:
    """OpenBLAS (numpy's) picks its kernels by CPU, and the AVX-512 ones (SkylakeX: also this session's AMD
    EPYC) round differently from the AVX2 ones (Haswell) that every store and the report were made with:
    the Python control step's least squares (np.linalg.lstsq: the pace gait's singular solve, three or four
    stance feet with stance on contact) came out different here (the stop-time table's stance-on-contact
    rows, the pace gait's). So on x86-64 with AVX2 and FMA the Haswell kernels, unless OPENBLAS_CORETYPE is
    set; OpenBLAS reads it when numpy loads: where numpy was imported first, say so."""
    if "OPENBLAS_CORETYPE" not in _os.environ and _haswell_capable():
        _os.environ["OPENBLAS_CORETYPE"] = "Haswell"
        import sys as _sys

        if "numpy" in _sys.modules:
            import warnings

            warnings.warn("numpy was imported before repro, so OpenBLAS chose its kernels for this CPU: runs whose "
                          "control step solves least squares may differ in the last bits from the stores (import "
                          "repro first, or set OPENBLAS_CORETYPE=Haswell)", RuntimeWarning, stacklevel=2)  # fmt: skip


_pin_blas_kernel()
