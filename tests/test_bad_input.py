"""Issue 17, the hostile user: files that would hang or exhaust memory, include cycles, command-line misuse,
rich markup in user text. Each gives one clear line (file and field named), exit 2, no traceback."""

import os
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

import repro.config.experiment as experiment_module
from repro.cli import app

runner = CliRunner()
BAD = Path(__file__).parent / "bad_experiments"
CYCLES = BAD / "cycles"
MEMORY_BOUND_KB = 1_000_000  # the CLI itself is ~220 MB; the failures of issue 17 took 5-23 GB
HANG_GUARD_S = 120  # not a measurement: only so that a hang fails the test instead of the CI job


def _one_error_line(res, *fragments: str) -> str:
    lines = [line for line in res.output.splitlines() if line.strip()]
    assert res.exit_code == 2, res.output
    assert "Traceback" not in res.output
    assert len(lines) == 1 and lines[0].startswith("error: "), res.output
    for f in fragments:
        assert f in lines[0], (f, lines[0])
    return lines[0]


_MEASURE = """
import resource, subprocess, sys
res = subprocess.run([sys.executable, "-m", "repro.cli", *sys.argv[1:]], capture_output=True, text=True)
sys.stdout.write(res.stdout + res.stderr)
sys.stderr.write(f"{res.returncode} {resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss}")
"""


def _peak_rss_kb(args: list[str]) -> tuple[int, str, int]:
    """(exit code, output, peak RSS in KB) of `repro ARGS`, started from a small wrapper process (a child
    forked from this test process would start with its RSS)."""
    res = subprocess.run([sys.executable, "-c", _MEASURE, *args], capture_output=True, text=True,
                         timeout=HANG_GUARD_S)
    code, rss = map(int, res.stderr.split()[-2:])
    return code, res.stdout, rss


def test_files_that_would_exhaust_memory_are_refused_within_bounds(tmp_path):
    """Billion laughs at full size, 100 000-deep nesting, a 50 MB file, a 10^7-run sweep: one line each."""
    laughs = tmp_path / "laughs.yaml"
    laughs.write_text("name: lol\nx0: &a0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]\n"
                      + "".join(f"x{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]\n" for i in range(1, 9))
                      + "base: {duration: *a8}\n")
    deep = tmp_path / "deep.yaml"
    deep.write_text("name: deep\nbase: " + "[" * 100_000 + "]" * 100_000 + "\n")
    big = tmp_path / "big.yaml"
    with open(big, "w") as fh:
        fh.write("name: big\ndescription: '")
        fh.write("x" * (50 * 1024 * 1024))
        fh.write("'\n")
    grid = tmp_path / "grid.yaml"
    grid.write_text("name: grid\nsweep:\n  seed: [" + ", ".join(map(str, range(10_000))) + "]\n"
                    "  swing.mu: [" + ", ".join(f"{i / 10_000:.6f}" for i in range(1000)) + "]\n")
    files = [laughs, deep, big, grid]
    code, output, rss = _peak_rss_kb(["validate", *map(str, files)])
    assert code == 2 and "Traceback" not in output, output
    lines = [line for line in output.splitlines() if line.strip()]
    assert len(lines) == 4, output
    for path, fragment in zip(files, ("aliases expand to more than 100000 nodes", "nested deeper than 32 levels",
                                      "file is larger than 256 KB", "sweep: 10000000 runs (10000 seed x 1000 swing.mu)")):
        [line] = [line for line in lines if line.startswith(f"error: {path}")]
        assert fragment in line, line
    assert rss < MEMORY_BOUND_KB, f"peak RSS {rss} KB"


def test_huge_seed_count_is_refused_before_any_list_is_built(tmp_path):
    code, output, rss = _peak_rss_kb(["run", "flat-trot", "--seeds", "3000000000", "--out", str(tmp_path / "r")])
    assert code == 2 and output.strip() == "error: --seeds 3000000000: more than the limit of 1000", output
    assert rss < MEMORY_BOUND_KB and not (tmp_path / "r").exists()


def test_max_runs_raises_the_sweep_limit(tmp_path, monkeypatch):
    path = tmp_path / "wide.yaml"
    path.write_text("name: wide\nbase: {duration: 0.2, stats_start: 0.1}\nsweep:\n  seed: [0, 1, 2]\n")
    res = runner.invoke(app, ["run", str(path), "--out", str(tmp_path / "r"), "--max-runs", "2", "--no-record"])
    _one_error_line(res, f"{path}:3: sweep: 3 runs (3 seed), more than the limit of 2 (raise it with --max-runs)")
    res = runner.invoke(app, ["run", str(path), "--out", str(tmp_path / "r"), "--seeds", "5", "--max-runs", "4"])
    _one_error_line(res, "command line", "sweep: 5 runs (5 seed), more than the limit of 4")
    assert not (tmp_path / "r").exists()
    res = runner.invoke(app, ["run", str(path), "--out", str(tmp_path / "r"), "--max-runs", "3", "--no-record", "-j", "1"])
    assert res.exit_code == 0 and "wide: 3 runs (3 simulated, 0 reused)" in res.output, res.output


@pytest.fixture
def cycle_dir(monkeypatch):
    """experiments/ replaced by tests/bad_experiments/cycles (two cycles, a file that includes one, a valid file)."""
    monkeypatch.setattr(experiment_module, "EXPERIMENTS_DIR", CYCLES)
    return CYCLES


@pytest.mark.parametrize("name, chain", [
    ("cycle-a", "cycle-a.yaml -> cycle-b.yaml -> cycle-a.yaml"),
    ("cycle-b", "cycle-b.yaml -> cycle-a.yaml -> cycle-b.yaml"),
    ("cycle-self", "cycle-self.yaml -> cycle-self.yaml"),
    ("cycle-outer", "cycle-a.yaml -> cycle-b.yaml -> cycle-a.yaml"),
])
def test_include_cycles_are_printed(cycle_dir, tmp_path, name, chain):
    for target in (name, str(cycle_dir / f"{name}.yaml")):  # by name and by path: the same cycle
        res = runner.invoke(app, ["validate", target])
        _one_error_line(res, "include cycle: " + chain)
        res = runner.invoke(app, ["run", target, "--out", str(tmp_path / "never")])
        _one_error_line(res, "include cycle: " + chain)
    assert not (tmp_path / "never").exists()


def test_list_shows_invalid_files_and_lists_the_rest(cycle_dir, monkeypatch):
    import repro.cli as cli
    from rich.console import Console

    monkeypatch.setattr(cli, "out", Console(width=400))  # one table row per line
    res = runner.invoke(app, ["list"])
    assert res.exit_code == 0 and "Traceback" not in res.output, res.output
    rows = {line.split("│")[1].strip(): line for line in res.output.splitlines() if line.count("│") >= 3}
    assert {"cycle-a", "cycle-b", "cycle-self", "cycle-outer", "plain"} <= set(rows)
    for name in ("cycle-a", "cycle-b", "cycle-self", "cycle-outer"):
        assert "invalid:" in rows[name] and "include cycle" in rows[name]
    # the valid file: its run count and its description, which is not markup, printed as written
    assert "│ 1 " in rows["plain"] and "[/red] a valid experiment" in rows["plain"] and "[bold]" in rows["plain"]


def test_markup_in_descriptions_and_paths_is_printed_as_text(cycle_dir, tmp_path):
    out = tmp_path / "o[/b]x[bold red]"
    res = runner.invoke(app, ["run", "plain", "--out", str(out), "--no-record", "-j", "1"])
    assert res.exit_code == 0 and "Traceback" not in res.output, res.output
    assert f"plain: 1 runs (1 simulated, 0 reused), 0 fell, 0 failed -> {out}/plain" in res.output
    path = tmp_path / "d[" / "b]x[red]" / "p.yaml"  # .../d[/b]x[red]/p.yaml
    path.parent.mkdir(parents=True)
    path.write_text("name: p\nbase: {duration: oops}\n")
    _one_error_line(runner.invoke(app, ["validate", str(path)]), f"{path}:2: base.duration")
    # report: its store and output paths are user text too (this store has none of the report's runs)
    res = runner.invoke(app, ["report", "--runs", str(out), "--out", str(tmp_path / "r[/b]")])
    _one_error_line(res, f"{out}: no runs of the report's experiments in this store, nothing written")


@pytest.mark.parametrize("args, fragment", [
    (["--set", "seed=true"], "command line: base.seed: Input should be a number, not the boolean true"),
    (["--set", "duration=.inf"], "command line: base.duration: Input should be a finite number"),
    (["--set", "swing.liftoff_blend=0"], "base.swing.liftoff_blend: Input should be true or false, not the number 0"),
    (["--set", "sweep.seed=[3, 3]"], "sweep.seed: value 3 is repeated"),
    (["--duration", "nan"], "command line: base.duration: Input should be a finite number"),
    (["--duration", "inf"], "command line: base.duration: Input should be a finite number"),
    (["--seeds", "0"], "--seeds 0: must be at least 1"),
    (["--seeds", "1001"], "--seeds 1001: more than the limit of 1000"),
    (["-j", "0"], "--jobs 0: must be at least 1"),
    (["--max-runs", "0"], "--max-runs 0: must be at least 1"),
    (["--set", "a.b"], "--set 'a.b': expected dotted.path=value"),
    (["--set", "seed={"], "--set 'seed={': value is not valid YAML"),
])
def test_command_line_misuse(tmp_path, args, fragment):
    res = runner.invoke(app, ["run", "flat-trot", "--out", str(tmp_path / "r"), *args])
    _one_error_line(res, fragment)
    assert not (tmp_path / "r").exists()


def test_jobs_are_capped_at_the_cores(tmp_path):
    path = tmp_path / "two.yaml"
    path.write_text("name: two\nbase: {duration: 0.2, stats_start: 0.1}\nsweep:\n  seed: [0, 1]\n")
    res = runner.invoke(app, ["run", str(path), "--out", str(tmp_path / "r"), "-j", "1000", "--no-record"])
    assert res.exit_code == 0, res.output
    cores = os.cpu_count() or 1
    assert f"note: --jobs 1000: using {cores} workers (one per core of this machine)" in res.output
    assert "two: 2 runs (2 simulated, 0 reused)" in res.output


def test_yaml_1_2_floats_are_numbers():
    """PyYAML reads 1e-3 as a string; with numbers strict, such a value must be read as the float it is."""
    from repro.config.files import parse_yaml

    data, _ = parse_yaml("a: [1e-3, 1.0e12, -2E+2, 1.5, 3, 1e, .inf]\n", "s")
    assert data["a"] == [0.001, 1e12, -200.0, 1.5, 3, "1e", float("inf")]
    assert [type(v) for v in data["a"][:5]] == [float, float, float, float, int]


def test_the_first_wrong_field_in_the_file_s_order_is_the_one_named():
    """Two wrong scalars in one section: the message names the first as written (the validator's
    per-class cache must not reorder them)."""
    from pydantic import ValidationError

    from repro.config.schema import RobotConfig

    for data, first in (({"shin_mass": True, "trunk_length": "x"}, "shin_mass"),
                        ({"trunk_length": "x", "shin_mass": True}, "trunk_length")):  # fmt: skip
        with pytest.raises(ValidationError) as info:
            RobotConfig.model_validate(data)
        assert str(info.value).splitlines()[1].strip().startswith(f"{first}: Input should be a number")


@pytest.mark.parametrize("text, named", [
    ("base: {conditions: {link_mass_scale: [1, 1, 1, true, 1, 1, 1, 1]}}", "link_mass_scale.3: Input should be a number, not the boolean true"),
    ("base: {conditions: {init_tilt_deg: [true, 0, 0]}}", "init_tilt_deg.0: Input should be a number, not the boolean true"),
    ("base: {physics: {solimp: [0.9, 0.95, 0.001, 0.5, false]}}", "solimp.4: Input should be a number, not the boolean false"),
    ("base: {}\none_at_a_time:\n  gait.swing_period: {times: [0.5, true]}", "times.1: Input should be a number, not the boolean true"),
])  # fmt: skip
def test_booleans_are_refused_in_every_element_of_a_number_list(tmp_path, text, named):
    """Tuples of any length, optional tuples and lists of numbers: each element is checked, not the first."""
    path = tmp_path / "elements.yaml"
    path.write_text(f"name: elements\n{text}\n")
    with pytest.raises(experiment_module.ConfigError, match=named.replace(".", r"\.")):
        experiment_module.load_experiment(str(path))


def test_the_strict_scalar_check_is_the_plain_per_field_one():
    """Strict's before-validator (a fast path per field: repro.config.schema._field_checks) refuses exactly
    what _strict_scalar refuses for each scalar and each element of a tuple or list of scalars, in the
    input's order: random inputs to every model class, against that definition written out plainly."""
    import random
    import types
    import typing

    import numpy as np
    from pydantic_core import PydanticCustomError

    from repro.config import schema

    def element_types(annotation):  # (fixed element types) or (element type, Ellipsis), through Annotated/Optional
        origin, args = typing.get_origin(annotation), typing.get_args(annotation)
        if origin is typing.Annotated:
            return element_types(args[0])
        if origin in (typing.Union, types.UnionType):
            rest = [a for a in args if a is not type(None)]
            return element_types(rest[0]) if len(rest) == 1 else None
        if origin is tuple:
            return args
        if origin is list:
            return (args[0], ...)
        return None

    def reference(cls, data):
        for name, value in data.items():
            field = cls.model_fields.get(name) if isinstance(name, str) else None
            if field is None:
                continue
            elements = element_types(field.annotation)
            if elements is None:
                if problem := schema._strict_scalar(value, schema._scalar_kinds(field.annotation)):
                    return name, problem
            elif isinstance(value, (list, tuple)):
                each = elements[0] if len(elements) == 2 and elements[1] is Ellipsis else None
                for i, item in enumerate(value if each is not None else value[: len(elements)]):
                    if problem := schema._strict_scalar(item, schema._scalar_kinds(each if each is not None else elements[i])):
                        return f"{name}.{i}", problem
        return None

    def refused(cls, data):
        try:
            schema.Strict._no_bool_number_coercion.__func__(cls, data)
        except PydanticCustomError as exc:
            return exc.context["field"], exc.context["reason"]
        return None

    classes = [c for c in vars(schema).values() if isinstance(c, type) and issubclass(c, schema.Strict) and c is not schema.Strict]
    values = [None, True, False, 0, 1, 2.5, -0.0, "x", [1, 2], (True, 1.0), [None], {"a": 1}, np.float64(1),
              np.int64(3), np.bool_(True), [1.0, True, "s"], (), 10**30]  # fmt: skip
    rng, refusals = random.Random(0), 0
    assert len(classes) > 15
    for cls in classes:
        names = [*cls.model_fields, "unknown", 3]
        for _ in range(1000):
            data = {rng.choice(names): rng.choice(values) for _ in range(rng.randint(0, 6))}
            want = reference(cls, data)
            assert refused(cls, data) == want, (cls.__name__, data)
            refusals += want is not None
    assert refusals > 1000  # the inputs do reach the refusals
