"""The run store: DIR/<experiment>/<run_id>/{config.yaml, timeseries.parquet, summary.json, provenance.json}.

run_id is a stable hash of the resolved run config and the code version of the simulation
(repro/config/schema.py and repro/{model,control,sim}), so a finished run is found again and reused, and any change to the
physics or control code yields new ids. A run folder is written in a temporary sibling and renamed
into place: a run folder either is complete or does not exist.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import shutil
import subprocess
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from datetime import datetime, timezone
from functools import lru_cache
from pathlib import Path
from typing import Any, Iterator

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import yaml

import repro
from repro.config.schema import RunConfig

PACKAGE_DIR = Path(repro.__file__).resolve().parent
# What a run's result depends on besides its resolved config: the schema (derived values such as the
# substeps and target speed) and the model, controller and loop code. Loading and sweep expansion
# (config/files.py, config/experiment.py) produce the resolved config and are covered by it.
SIM_SOURCES = ("config/schema.py", "model/*.py", "control/*.py", "control/*.c", "sim/*.py")
TMP_PREFIX = ".tmp-"
CONFIG_FILE, TIMESERIES_FILE, SUMMARY_FILE, PROVENANCE_FILE = (
    "config.yaml", "timeseries.parquet", "summary.json", "provenance.json",
)  # fmt: skip
RECORDING_FILE = "recording.rrd"


@lru_cache(maxsize=1)
def code_version() -> str:
    """Hash of the simulation source files and the package version."""
    h = hashlib.sha256(repro.__version__.encode())
    for pattern in SIM_SOURCES:
        for path in sorted(PACKAGE_DIR.glob(pattern)):
            h.update(path.relative_to(PACKAGE_DIR).as_posix().encode())
            h.update(path.read_bytes())
    return h.hexdigest()[:12]


def config_dict(cfg: RunConfig) -> dict[str, Any]:
    return cfg.model_dump(mode="json")


def run_id(cfg: RunConfig) -> str:
    blob = json.dumps({"config": config_dict(cfg), "code": code_version()}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


@lru_cache(maxsize=1)
def _git_state() -> tuple[str | None, bool | None]:
    root = PACKAGE_DIR.parent
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=5, check=True
        ).stdout.strip()
        dirty = bool(
            subprocess.run(
                ["git", "status", "--porcelain", "--untracked-files=no"],
                cwd=root, capture_output=True, text=True, timeout=5, check=True,
            ).stdout.strip()
        )  # fmt: skip
        return commit, dirty
    except (OSError, subprocess.SubprocessError):
        return None, None


def provenance(started: datetime) -> dict[str, Any]:
    import dm_control
    import mujoco
    import numpy

    commit, dirty = _git_state()
    return {
        "git_commit": commit,
        "git_dirty": dirty,
        "code_version": code_version(),
        "repro": repro.__version__,
        "mujoco": mujoco.__version__,
        "dm_control": getattr(dm_control, "__version__", None) or _dist_version("dm-control"),
        "numpy": numpy.__version__,
        "python": platform.python_version(),
        "platform": platform.platform(),
        "machine": platform.machine(),
        "worker": f"{platform.node()}:{os.getpid()}",  # which machine and process ran it (Ray: which node)
        "started_utc": started.astimezone(timezone.utc).isoformat(timespec="seconds"),
    }


def _dist_version(name: str) -> str | None:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(name)
    except PackageNotFoundError:
        return None


class StoreError(ValueError):
    """The run store cannot be used (one-line message)."""


class RunStore:
    def __init__(self, root: Path):
        self.root = Path(root)

    def prepare(self) -> None:
        """Create the store folder and prove it is writable, before any run starts."""
        try:
            self.root.mkdir(parents=True, exist_ok=True)
            probe = self.root / f"{TMP_PREFIX}probe-{os.getpid()}"
            probe.write_text("")
            probe.unlink()
        except OSError as exc:
            raise StoreError(f"--out {self.root}: cannot write the run store ({exc.strerror or exc})") from None

    def run_dir(self, experiment: str, rid: str) -> Path:
        return self.root / experiment / rid

    def is_complete(self, experiment: str, rid: str) -> bool:
        return (self.run_dir(experiment, rid) / SUMMARY_FILE).is_file()

    def read_summary(self, experiment: str, rid: str) -> dict[str, Any]:
        return json.loads((self.run_dir(experiment, rid) / SUMMARY_FILE).read_text())

    @contextmanager
    def _staged(self, experiment: str, rid: str) -> Iterator[Path]:
        """A temporary sibling folder, renamed into place when the block succeeds (atomic on one filesystem)."""
        final = self.run_dir(experiment, rid)
        final.parent.mkdir(parents=True, exist_ok=True)
        tmp = final.parent / f"{TMP_PREFIX}{rid}-{os.getpid()}"
        if tmp.exists():
            shutil.rmtree(tmp)
        tmp.mkdir()
        yield tmp
        if final.exists():
            shutil.rmtree(final)  # --force, or a concurrent writer of the same deterministic run
        os.replace(tmp, final)

    def write_run(
        self,
        experiment: str,
        cfg: RunConfig,
        timeseries: pd.DataFrame | None,
        summary: dict[str, Any],
        prov: dict[str, Any],
        writers: dict[str, Callable[[Path], None]] | None = None,
    ) -> Path:
        """Write a run folder atomically. writers: more files, each made by a function of its path.

        The writers (the recording) run on threads of their own while the parquet file is written: its
        encoding releases the GIL, so what holds the GIL (the table's conversion, the YAML) is done
        first. Any error of a writer is raised here, and the run is then not complete."""
        config_text = yaml.safe_dump(config_dict(cfg), sort_keys=False)
        # DataFrame.to_parquet(index=False) in two steps (GIL-bound, GIL-free), without dictionary pages:
        # every float of a timeseries is distinct, and trying them cost 2/3 of the write and 0.5 MB.
        table = None if timeseries is None else pa.Table.from_pandas(timeseries, preserve_index=False)
        with self._staged(experiment, summary["run_id"]) as tmp:
            with ThreadPoolExecutor(max_workers=max(1, len(writers or {}))) as pool:
                pending = [pool.submit(write, tmp / name) for name, write in (writers or {}).items()]
                (tmp / CONFIG_FILE).write_text(config_text)
                if table is not None:
                    pq.write_table(table, tmp / TIMESERIES_FILE, use_dictionary=False)
                for done in pending:
                    done.result()
            (tmp / PROVENANCE_FILE).write_text(json.dumps(prov, indent=2))
            # summary.json last: its presence is what marks a run complete.
            (tmp / SUMMARY_FILE).write_text(json.dumps(summary, indent=2))
        return self.run_dir(experiment, summary["run_id"])

    def write_files(self, experiment: str, rid: str, files: dict[str, bytes]) -> Path:
        """Place a run made elsewhere (a Ray worker), staged like write_run."""
        with self._staged(experiment, rid) as tmp:
            for name, data in sorted(files.items(), key=lambda kv: kv[0] == SUMMARY_FILE):  # summary last
                (tmp / name).write_bytes(data)
        return self.run_dir(experiment, rid)

    def clean_temporaries(self, experiment: str) -> int:
        """Remove folders left by interrupted runs (never complete runs)."""
        folder = self.root / experiment
        n = 0
        if folder.is_dir():
            for tmp in folder.glob(f"{TMP_PREFIX}*"):
                shutil.rmtree(tmp, ignore_errors=True)
                n += 1
        return n

    def experiment_summaries(self, experiment: str) -> list[dict[str, Any]]:
        folder = self.root / experiment
        if not folder.is_dir():
            return []
        out = []
        for path in sorted(folder.glob(f"*/{SUMMARY_FILE}")):
            if not path.parent.name.startswith(TMP_PREFIX):
                out.append(json.loads(path.read_text()))
        return out


def now() -> datetime:
    return datetime.now(timezone.utc)
