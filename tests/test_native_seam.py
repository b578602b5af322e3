"""Where the C step applies, and the one table both sides are built from.

- A controller whose swing or stance policy has no C kernel (here: subclasses defined in this file, as a
  plug-in controller would bring) runs on the Python step, says why, and gives the numbers of the Python
  step; REPRO_BACKEND=native then is an error naming the controller.
- A build from other sources than those beside it is refused (auto: the Python step, with the reason).
- The parameter dict, the generated C parser and the C step agree with native_table.FIELDS; the shared
  constants have one definition; the run's code version covers every file the extension is built from.
"""

from __future__ import annotations

import fnmatch
import re

import numpy as np
import pytest

from repro.config.schema import RunConfig
from repro import native_table
from repro.control import gait, vmc
from repro.model import kinematics
from repro.control.controllers import CycloidSwing, GaitController, PlannedStance, Proposed, VirtualModelStance
from repro.registry import controllers as registry
from repro.sim import steppers
from repro.sim.episode import make_physics, run_episode
from repro.sim.timeseries import StepLog
from repro.store import runstore

SHORT = {"duration": 1.5, "stats_start": 0.5, "seed": 7}


class MySwing(CycloidSwing):
    """A user's swing policy: the paper's cycloid, as a class the C step does not know."""


class MyStance(PlannedStance):
    pass


def _step_for(cfg: RunConfig, controller: GaitController, backend: str | None = None):
    physics, terrain = make_physics(cfg)
    m = physics.model.ptr
    log = StepLog(10, m.nq, m.nv, m.nsensordata)
    return steppers.make_step(cfg, physics, terrain, controller, np.random.default_rng(0), log, backend)


@pytest.mark.parametrize("name, parts, missing", [
    ("proposed", (MySwing, VirtualModelStance), "MySwing"),
    ("trajectory", (CycloidSwing, MyStance), "MyStance"),
    ("trajectory", (MySwing, MyStance), "MySwing, MyStance"),
])  # fmt: skip
def test_a_policy_without_a_kernel_runs_on_the_python_step(name, parts, missing):
    cfg = RunConfig.model_validate(SHORT | {"controller": {"name": name}, "terrain": "uneven"})
    reference = run_episode(cfg, backend="python")  # the registered controller, on the Python step
    assert steppers.native_available(), steppers.NATIVE_UNAVAILABLE
    plugin = f"seam-{name}-{'-'.join(p.__name__ for p in parts)}"
    registry.register(type(plugin, (GaitController,), {"swing_policy": parts[0], "stance_policy": parts[1]}), name=plugin)
    cfg = cfg.model_copy(update={"controller": cfg.controller.model_copy(update={"name": plugin})})

    step = _step_for(cfg, registry.get(plugin).cls(cfg))
    assert (step.backend, step.reason) == ("python", f"controller {plugin} has no native kernel ({missing})")
    plugged = run_episode(cfg)  # auto
    assert plugged.backend == "python"
    assert plugged.status == reference.status == "ok"
    assert plugged.timeseries.equals(reference.timeseries)
    with pytest.raises(RuntimeError, match=f"REPRO_BACKEND=native: controller {plugin} has no native kernel"):
        run_episode(cfg, backend="native")


class MyController(Proposed):
    """A changed step around the paper's policies: the C step cannot know what __call__ does now."""

    def __call__(self, obs):
        return super().__call__(obs)


def test_a_controller_with_its_own_step_runs_on_the_python_step():
    cfg = RunConfig.model_validate(SHORT)
    step = _step_for(cfg, MyController(cfg))
    assert (step.backend, step.reason) == ("python", "controller proposed has no native kernel (MyController.__call__)")
    with pytest.raises(RuntimeError, match=r"no native kernel \(MyController.__call__\)"):
        _step_for(cfg, MyController(cfg), "native")


def test_a_registered_controller_runs_on_the_c_step_with_no_reason():
    cfg = RunConfig.model_validate(SHORT)
    step = _step_for(cfg, Proposed(cfg))
    assert (step.backend, step.reason) == ("native", "")
    forced = _step_for(cfg, Proposed(cfg), "python")
    assert (forced.backend, forced.reason) == ("python", "")  # asked for: no fallback to explain
    noisy = RunConfig.model_validate(SHORT | {"noise": {"gyro_rad_s": 0.01}})
    assert _step_for(noisy, Proposed(noisy)).reason == "sensor noise (noise.*)"


def test_a_stale_build_is_refused(monkeypatch, tmp_path):
    source = tmp_path / "_native.c"
    source.write_bytes(native_table.SOURCE.read_bytes() + b"\n/* edited after the build */\n")
    monkeypatch.setattr(native_table, "SOURCE", source)
    native, reason = steppers._load_native()
    assert native is None and reason.startswith("repro.control._native is stale")
    assert native_table.source_hash(source) in reason

    monkeypatch.setattr(steppers, "_native", None)
    monkeypatch.setattr(steppers, "NATIVE_UNAVAILABLE", reason)
    cfg = RunConfig.model_validate(SHORT)
    step = _step_for(cfg, Proposed(cfg))
    assert (step.backend, step.reason) == ("python", reason)
    with pytest.raises(RuntimeError, match="REPRO_BACKEND=native: repro.control._native is stale"):
        run_episode(cfg, backend="native")


def test_the_source_hash_covers_the_c_source_the_table_and_the_flags(monkeypatch):
    before = native_table.source_hash()
    monkeypatch.setitem(native_table.STRICT_FP, "unix", ["-O3", "-ffast-math"])
    assert native_table.source_hash() != before
    monkeypatch.undo()
    monkeypatch.setattr(native_table, "FIELDS", native_table.FIELDS[:-1])
    assert native_table.source_hash() != before


def test_the_params_dict_is_exactly_the_table(monkeypatch):
    cfg = RunConfig.model_validate(SHORT)
    kind, params = steppers.NATIVE_SWING[CycloidSwing]
    monkeypatch.setitem(steppers.NATIVE_SWING, CycloidSwing, (kind, lambda s: params(s) | {"swing_ki": 1.0}))
    with pytest.raises(AssertionError, match="swing_ki"):
        _step_for(cfg, Proposed(cfg))


def test_the_generated_parser_refuses_a_dict_not_of_the_table():
    native = steppers._native
    assert native is not None, steppers.NATIVE_UNAVAILABLE
    with pytest.raises(ValueError, match=f"0 parameters given, the table has {len(native_table.FIELDS)}"):
        native.create({})
    renamed = {f.name: 0 for f in native_table.FIELDS[1:]} | {"qpos_": 0}
    with pytest.raises(KeyError, match="missing pointer qpos"):
        native.create(renamed)
    short = {f.name: [0.0] * f.length if f.length > 1 else 0 for f in native_table.FIELDS} | {"offsets": [0.0, 0.5]}
    with pytest.raises(ValueError, match="offsets needs 4 values"):
        native.create(short)


def test_every_table_field_is_read_by_the_c_step():
    c_source = native_table.SOURCE.read_text()
    unread = [f.name for f in native_table.FIELDS if not re.search(rf"c->{f.name}\b", c_source)]
    assert not unread


def test_the_shared_constants_have_one_definition():
    assert vmc.G is native_table.G and gait.EPS is native_table.EPS
    assert vmc.solve_pair.__defaults__ == (native_table.SINGULAR_TOL,)
    assert kinematics.damped_inverse_velocity.__defaults__ == (native_table.DAMPING,)
    header = native_table.header()
    for name, value in native_table.CONSTANTS.items():  # the C literal reads back as the same double
        literal = re.search(rf"#define {name} (\S+)", header).group(1)
        assert float(literal) == value
    c_source = native_table.SOURCE.read_text()
    for literal in ("9.81", "1e-3", "1e-6", "3.14159"):  # not written again in C
        assert literal not in c_source


def test_the_code_version_covers_what_the_extension_is_built_from():
    built_from = [native_table.SOURCE, native_table.__file__]  # the C source; the table (header, flags)
    for path in built_from:
        rel = runstore.PACKAGE_DIR.joinpath(path).resolve().relative_to(runstore.PACKAGE_DIR).as_posix()
        assert any(fnmatch.fnmatch(rel, pattern) for pattern in runstore.SIM_SOURCES), rel
