"""The contact and solver settings of `physics.*` and the foot shapes reach MuJoCo's compiled model (read back
from MjModel), and the defaults change nothing."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from repro.config.schema import RunConfig
from repro.model.scene import build_scene


def compiled(over: dict) -> mujoco.MjModel:
    scene = build_scene(RunConfig.model_validate(over))
    return mujoco.MjModel.from_xml_string(scene.mjcf_model.to_xml_string(), scene.mjcf_model.get_assets())


def colliding(m: mujoco.MjModel) -> np.ndarray:
    return np.flatnonzero((m.geom_contype != 0) | (m.geom_conaffinity != 0))


def test_defaults_are_mujocos_own():
    """Written explicitly, the defaults compile to the arrays MuJoCo makes when nothing is written."""
    m = compiled({})
    bare = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='1'/></worldbody></mujoco>")
    for name in ("cone", "impratio", "solver", "iterations"):
        assert getattr(m.opt, name) == getattr(bare.opt, name), name
    ids = colliding(m)
    assert len(ids) >= 7  # trunk, four feet, heightfield, fallback plane
    assert (m.geom_condim[ids] == bare.geom_condim[0]).all()
    assert np.array_equal(m.geom_solref[ids], np.repeat(bare.geom_solref[:1], len(ids), 0))
    assert np.array_equal(m.geom_solimp[ids], np.repeat(bare.geom_solimp[:1], len(ids), 0))


def test_settings_reach_the_compiled_model():
    m = compiled({"physics": {"cone": "elliptic", "condim": 6, "impratio": 10, "solref": [0.04, 0.7],
                              "solimp": [0.8, 0.9, 0.002, 0.4, 3], "solver": "PGS", "iterations": 10}})
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC and m.opt.solver == mujoco.mjtSolver.mjSOL_PGS
    assert m.opt.impratio == 10 and m.opt.iterations == 10
    ids = colliding(m)
    assert (m.geom_condim[ids] == 6).all()
    assert np.allclose(m.geom_solref[ids], [0.04, 0.7]) and np.allclose(m.geom_solimp[ids], [0.8, 0.9, 0.002, 0.4, 3])


@pytest.mark.parametrize("shape", ["capsule", "box"])
def test_foot_shapes_share_the_cylinders_footprint(shape):
    """Across the body (y) every shape spans 2 half_width, along it (x) and down 2 radius (the foot's AABB)."""
    def extent(over):
        m = compiled({"robot": {"foot": over}})
        i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "quadruped/LF_foot")
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        r = d.geom_xmat[i].reshape(3, 3)
        half = {"box": m.geom_size[i], "cylinder": [m.geom_size[i][0]] * 2 + [m.geom_size[i][1]],
                "capsule": [m.geom_size[i][0]] * 2 + [m.geom_size[i][1] + m.geom_size[i][0]]}[over.get("shape", "cylinder")]
        return np.abs(r) @ np.array(half), mujoco.mjtGeom(m.geom_type[i]).name

    ref, ref_type = extent({})
    got, got_type = extent({"shape": shape})
    assert ref_type == "mjGEOM_CYLINDER" and got_type == f"mjGEOM_{shape.upper()}"
    assert np.allclose(got, ref, atol=1e-9), (got, ref)


@pytest.mark.parametrize("physics, field", [({"solref": [0.004, 1.0]}, "solref time constant"),
                                            ({"solimp": [0.9, 0.8, 0.001, 0.5, 2]}, "dmin <= dmax"),
                                            ({"condim": 5}, "condim"), ({"solver": "newton"}, "solver")])
def test_impossible_settings_are_refused(physics, field):
    with pytest.raises(ValueError, match=field):
        RunConfig.model_validate({"physics": physics})
