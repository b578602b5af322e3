"""numpy's BLAS kernels pinned (repro/__init__.py): the Python control step's least squares gives the same
bits on a CPU whose OpenBLAS would pick its AVX-512 kernels (SkylakeX) as with the AVX2 ones (Haswell)
the stores were made with. Each case in a fresh process: OpenBLAS reads its setting when numpy loads."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from repro import _haswell_capable  # where the pin applies

ROOT = Path(__file__).resolve().parents[1]

# the pace gait's singular pair (least squares) and four stance feet (stance on contact)
_SOLVE = """
import hashlib, os
import repro
import numpy as np
from repro.control.vmc import foot_forces
from repro.store.runstore import _versions
rng = np.random.default_rng(5)
h = hashlib.sha256()
for _ in range(200):
    rhs = rng.normal(size=6) * 100
    feet = [tuple(rng.normal(size=3) * 0.3) for _ in range(4)]
    pace = [(0.5, 0.25, -0.6), (-0.5, 0.25, -0.6)]  # one side's feet: Q singular
    for forces in (foot_forces(rhs, feet)[0], foot_forces(rhs, pace)[0]):
        h.update(np.asarray(forces).tobytes())
print(_versions()["openblas_core"], os.environ.get("OPENBLAS_CORETYPE") or "-", h.hexdigest()[:16])
"""


def _run(env_over: dict[str, str]) -> list[str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    env.pop("OPENBLAS_CORETYPE", None)
    env.update(env_over)
    out = subprocess.run([sys.executable, "-c", _SOLVE], capture_output=True, text=True, env=env, cwd=ROOT,
                         check=True, timeout=120)  # fmt: skip
    return out.stdout.split()


@pytest.mark.skipif(not _haswell_capable(), reason="the pin applies to x86-64 with AVX2 and FMA")
def test_least_squares_are_the_haswell_kernels_bits_whatever_the_cpu_picks():
    pinned = _run({})  # repro sets OPENBLAS_CORETYPE before numpy loads
    explicit = _run({"OPENBLAS_CORETYPE": "Haswell"})
    assert pinned[:2] == ["Haswell", "Haswell"] and pinned[2] == explicit[2]
    chosen = _run({"OPENBLAS_CORETYPE": ""})  # set (empty): not pinned, OpenBLAS picks for this CPU
    assert chosen[1] == "-" and (chosen[0] != "Haswell" or chosen[2] == pinned[2])  # a Haswell pick: the same bits


def test_a_process_that_imported_numpy_first_is_told(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    env.pop("OPENBLAS_CORETYPE", None)
    out = subprocess.run([sys.executable, "-W", "always", "-c", "import numpy, repro"], capture_output=True, text=True,
                         env=env, cwd=ROOT, timeout=60)  # fmt: skip
    if _haswell_capable():
        assert "numpy was imported before repro" in out.stderr
    else:
        assert out.stderr == ""
