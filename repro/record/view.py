"""Open the Rerun viewer (native, or the web viewer on localhost) on recorded runs.

A target is a run folder path, `<experiment>/<run_id>`, a run_id prefix, or an experiment name. One run
opens its recording. Several (an experiment) open one comparison recording built from their run
folders (`repro.record.compare`): the runs side by side and overlaid in one view, named by what differs
between them, instead of one recording per run.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from repro.config.files import EXPERIMENTS_DIR, ConfigError
from repro.store.runstore import RECORDING_FILE, SUMMARY_FILE, TMP_PREFIX

DEFAULT_RUNS = Path("runs")


def view_target(target: str, runs_dir: Path, web: bool) -> None:
    """Resolve `target` to recordings and run the viewer on them until it is closed (or Ctrl-C)."""
    recordings = resolve_recordings(target, runs_dir)
    if len(recordings) > 1:
        from repro.record.compare import comparison_recording

        print(f"comparing {len(recordings)} runs in one recording ...", file=sys.stderr)
        recordings = [comparison_recording([p.parent for p in recordings])]
    cmd = viewer_command(recordings, web)
    try:
        subprocess.run(cmd, check=False)
    except KeyboardInterrupt:  # the normal way to stop the web server
        pass


def viewer_command(recordings: list[Path], web: bool) -> list[str]:
    # `python -m rerun` runs the viewer binary shipped with the installed SDK (same version as the files).
    cmd = [sys.executable, "-m", "rerun"]
    if web:
        cmd += ["--web-viewer", "--bind", "127.0.0.1"]
    return cmd + [str(p) for p in recordings]


def resolve_recordings(target: str, runs_dir: Path) -> list[Path]:
    """The .rrd files of a run or an experiment; ConfigError (one line, naming the fix) otherwise."""
    runs_dir = Path(runs_dir)
    for folder in (Path(target), runs_dir / target):
        if _is_run(folder):
            return [_recording_of(folder, runs_dir)]
        if folder.is_dir():
            runs = sorted(p for p in folder.iterdir() if _is_run(p))
            if runs:
                found = [p / RECORDING_FILE for p in runs if (p / RECORDING_FILE).is_file()]
                if not found:
                    raise ConfigError(f"no recording in {folder} ({len(runs)} runs): run {_rerun_hint(runs[0], runs_dir)}")
                return found
    matches = sorted(p for p in runs_dir.glob(f"*/{target}*") if _is_run(p)) if "/" not in target else []
    if len(matches) == 1:
        return [_recording_of(matches[0], runs_dir)]
    if len(matches) > 1:
        names = ", ".join(f"{p.parent.name}/{p.name}" for p in matches[:4]) + (", ..." if len(matches) > 4 else "")
        raise ConfigError(f"run id prefix '{target}' is ambiguous in {runs_dir}: {names}")
    name = target.split("/")[0]
    if not (EXPERIMENTS_DIR / f"{name}.yaml").is_file():
        raise ConfigError(f"no run or experiment '{target}' in {runs_dir} (and no experiment '{name}': see 'repro list')")
    raise ConfigError(f"no run or experiment '{target}' in {runs_dir}: run 'repro run {name}{_out(runs_dir)}'")


def _is_run(folder: Path) -> bool:
    return not folder.name.startswith(TMP_PREFIX) and (folder / SUMMARY_FILE).is_file()


def _recording_of(run: Path, runs_dir: Path) -> Path:
    rrd = run / RECORDING_FILE
    if not rrd.is_file():
        raise ConfigError(f"no recording for {run.parent.name}/{run.name}: run {_rerun_hint(run, runs_dir)}")
    return rrd


def _rerun_hint(run: Path, runs_dir: Path) -> str:
    # --force: a finished run is reused, so without it nothing would be recorded.
    try:
        experiment = json.loads((run / SUMMARY_FILE).read_text()).get("experiment") or run.parent.name
    except (OSError, ValueError):
        experiment = run.parent.name
    return f"'repro run {experiment} --force{_out(runs_dir)}' (without --no-record)"


def _out(runs_dir: Path) -> str:
    return "" if Path(runs_dir) == DEFAULT_RUNS else f" --out {runs_dir}"
