"""The report's engine section on runs whose answer is known: a claim decided alike on both engines is robust,
one that only the second engine can decide is engine-dependent, one neither decides is untestable."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from repro.report.data import RunsData
from repro.report.sensitivity.engine import ENGINE_EXPERIMENT, engine_comparison


def _runs(ii_falls: bool) -> pd.DataFrame:
    rng = np.random.default_rng(0)
    rows = []
    for terrain in ("flat", "uneven"):
        for seed in range(20):
            for controller, speed in (("proposed", 0.36), ("trajectory", 0.27), ("vmc_fixed_swing", 0.10)):
                fell = controller == "vmc_fixed_swing" and ii_falls
                rows.append({
                    "controller": controller, "terrain_kind": terrain, "terrain_label": terrain, "seed": seed,
                    "terrain_height": 0.2 if terrain == "uneven" else 0.0, "duration_s": 20.0, "status": "fell" if fell else "ok",
                    "fell": fell, "mean_forward_speed_mps": np.nan if fell else speed + 0.005 * rng.standard_normal(),
                    # proposed vs (i): differences of +-0.5 deg by seed, mean 0: an interval straddling every margin
                    "roll_rms_deg": np.nan if fell else 1.0 + (0.5 * (-1) ** seed if controller == "proposed" else 0.0),
                    "pitch_rms_deg": np.nan if fell else 1.0 + 0.1 * rng.standard_normal(),
                })  # fmt: skip
    return pd.DataFrame(rows)


def _engines(mujoco: pd.DataFrame, bullet: pd.DataFrame) -> pd.DataFrame:
    return pd.concat([mujoco.assign(**{"axis_physics.engine": "mujoco"}), bullet.assign(**{"axis_physics.engine": "bullet"})])


def test_verdicts_side_by_side_on_known_runs():
    # (ii) falls always in the claims table and on MuJoCo without armature, never on PyBullet
    data = RunsData(Path("."), {"controller-comparison": _runs(ii_falls=True),
                                ENGINE_EXPERIMENT: _engines(_runs(ii_falls=True), _runs(ii_falls=False))})  # fmt: skip
    sec = engine_comparison(data)
    table = sec.table[0].drop_duplicates("claim").set_index("claim")
    across, armature = table.across_engines.to_dict(), table.with_armature.to_dict()
    assert across["flat-speed-vs-i"] == "robust"  # 0.36 against 0.27 m/s on both
    assert across["flat-speed-vs-ii"] == "engine-dependent"  # (ii) has no speed where it always falls
    assert across["flat-roll-vs-i"] == "untestable"  # no roll difference, wide interval: inconclusive on both
    assert armature["flat-speed-vs-ii"] == "untestable" and armature["flat-speed-vs-i"] == "robust"
    assert "flat-speed-vs-ii (inconclusive on MuJoCo, supported on PyBullet)" in sec.finding
    assert "Removing the armature alone (MuJoCo) changes: nothing" in sec.finding
    assert sec.figure is not None and sec.figure.fig is not None


def test_the_armature_case_is_told_apart():
    data = RunsData(Path("."), {"controller-comparison": _runs(ii_falls=False),
                                ENGINE_EXPERIMENT: _engines(_runs(ii_falls=True), _runs(ii_falls=True))})  # fmt: skip
    table = engine_comparison(data).table[0].drop_duplicates("claim").set_index("claim")
    assert table.with_armature["flat-speed-vs-ii"] == "armature-dependent"
    assert table.across_engines["flat-speed-vs-ii"] == "untestable"


def test_no_section_without_both_engines():
    data = RunsData(Path("."), {"controller-comparison": _runs(ii_falls=True),
                                ENGINE_EXPERIMENT: _runs(ii_falls=True).assign(**{"axis_physics.engine": "mujoco"})})
    assert engine_comparison(data).table is None
