"""Several runs (an experiment's) as one comparison recording, for `repro view EXPERIMENT`.

The viewer shows one recording at a time, so the runs go into one recording, each under an entity
prefix named by what differs between them (e.g. `proposed/uneven_0.20_m/seed_0/`). What differs is read
from the runs' config.yaml: the controller, the terrain, the seed, and any other leaf that is not the
same in every run. The runs are grouped into tabs by everything but the controller and the seed;
in a tab, the first seed of each controller is drawn in 3D (one following view each, side by side),
and roll, pitch and forward velocity of every run of the tab are overlaid, coloured by controller
(the colours are named in the roll plot's title; hovering a line names its run).

Built from the run folders (timeseries.parquet, config.yaml; no .rrd is read), written once into the
temporary directory under a name derived from the runs' ids (and this package's code), and reused while
they are the same.
"""

from __future__ import annotations

import hashlib
import json
import re
import tempfile
import uuid
from collections import defaultdict
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import rerun as rr
import yaml

from repro.config.schema import RunConfig
from repro.record.blueprint import comparison_blueprint
from repro.record.recording import APPLICATION_ID, run_parts, terrain_label
from repro.record.series import DEG, Frame, Static, Temporal, plot_path, send, time_column
from repro.store.runstore import CONFIG_FILE, SUMMARY_FILE, TIMESERIES_FILE

# Series colours, by controller (or whatever else tells the series of a tab apart).
PALETTE = [(60, 160, 230), (240, 140, 40), (90, 190, 90), (220, 80, 180), (200, 200, 90), (150, 110, 230)]
_COLOR_NAMES = ["blue", "orange", "green", "magenta", "olive", "violet"]
MAX_ROBOTS_PER_TAB = len(PALETTE)
ROBOT_EVERY = 4  # the robots in 3D at every 4th control step (50 Hz); the plots at every step
_PLOTTED = ("t_s", "roll_rad", "pitch_rad", "vel_heading_x_mps")


@dataclass(frozen=True)
class Run:
    folder: Path
    config: RunConfig
    labels: dict[str, str]  # what differs from the other runs: key -> value, in order


def _leaves(d: Any, prefix: str = "") -> Iterator[tuple[str, str]]:
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _leaves(v, f"{prefix}.{k}" if prefix else str(k))
    else:
        yield prefix, json.dumps(d)


def describe(configs: Sequence[RunConfig]) -> list[dict[str, str]]:
    """Per run, what differs between the runs: controller, terrain, other leaves, seed (in that order)."""
    flat = [dict(_leaves(c.model_dump(mode="json"))) for c in configs]
    keys = sorted({k for f in flat for k in f})
    differ = [k for k in keys if len({f.get(k) for f in flat}) > 1]
    out = []
    for cfg, f in zip(configs, flat):
        labels: dict[str, str] = {}
        if any(k == "controller.name" for k in differ):
            labels["controller"] = cfg.controller.name
        if any(k.startswith("terrain.") or k == "terrain_seed" for k in differ):
            labels["terrain"] = terrain_label(cfg)
        for k in differ:
            if k not in ("controller.name", "seed", "terrain_seed") and not k.startswith("terrain."):
                labels[k] = f"{k.rsplit('.', 1)[-1]}={f.get(k, 'null')}"
        if "seed" in differ:
            labels["seed"] = f"seed {cfg.seed}"
        out.append(labels)
    return out


def _part(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.=-]+", "_", name).strip("_") or "_"


def comparison_recording(folders: Sequence[Path], out_dir: Path | None = None) -> Path:
    """The runs' comparison recording (built if it is not there yet); returns its path."""
    folders = sorted(folders)
    code = sorted((p.name, p.read_bytes()) for p in Path(__file__).parent.glob("*.py"))  # a changed layout: a new file
    key = hashlib.sha256(json.dumps([f.name for f in folders]).encode() + repr(code).encode()).hexdigest()[:16]
    out_dir = Path(tempfile.gettempdir()) / "repro-view" if out_dir is None else out_dir
    path = out_dir / f"comparison-{key}.rrd"
    if not path.is_file():
        out_dir.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{uuid.uuid4().hex[:8]}.tmp")
        write_comparison(folders, tmp)
        tmp.replace(path)
    return path


@dataclass(frozen=True)
class Entry:
    run: Run
    tab: str  # the tab it is shown in
    value: str  # its series value (the controller), "" if none
    prefix: str  # its entities' path prefix
    name: str  # its name in the plots and 3D views: what differs within its tab


def write_comparison(folders: Sequence[Path], path: Path) -> None:
    configs = [RunConfig.model_validate(yaml.safe_load((f / CONFIG_FILE).read_text())) for f in folders]
    runs = [Run(f, c, labels) for f, c, labels in zip(folders, configs, describe(configs))]
    experiment = _experiment(folders[0])
    keys = list(runs[0].labels) if runs else []
    series_key = next((k for k in keys if k != "seed"), None)  # the controller, if it differs
    tab_keys = [k for k in keys if k not in (series_key, "seed")]
    values = sorted({r.labels.get(series_key, "") for r in runs})
    entries = [Entry(r, " · ".join(r.labels[k] for k in tab_keys) or experiment, r.labels.get(series_key, ""),
                     "/".join(_part(r.labels[k]) for k in keys) + "/",
                     " · ".join(v for k, v in r.labels.items() if k not in tab_keys) or r.folder.name) for r in runs]  # fmt: skip
    entries.sort(key=lambda e: (e.tab, values.index(e.value), e.run.config.seed))
    tabs: dict[str, list[Entry]] = defaultdict(list)
    for e in entries:
        tabs[e.tab].append(e)
    robots = set()  # the first seed of each series value of a tab is drawn in 3D
    for members in tabs.values():
        drawn: set[str] = set()
        for e in members:
            if e.value not in drawn and len(drawn) < MAX_ROBOTS_PER_TAB:
                drawn.add(e.value)
                robots.add(e.prefix)
    colors = ", ".join(f"{v} {_COLOR_NAMES[i % len(_COLOR_NAMES)]}" for i, v in enumerate(values) if v)
    blueprint = comparison_blueprint(
        [(tab, [(e.name, e.prefix) for e in members if e.prefix in robots], [e.prefix for e in members])
         for tab, members in tabs.items()], f"· {colors}" if colors else "")  # fmt: skip

    rec = rr.RecordingStream(APPLICATION_ID, recording_id=uuid.uuid5(uuid.NAMESPACE_URL, f"repro/compare/{path.stem}"),
                             send_properties=False)  # fmt: skip
    rec.save(path, default_blueprint=blueprint)  # the blueprint first: applied on every load
    rec.send_recording_name(f"{experiment}: {len(runs)} runs compared")
    for e in entries:  # one run's timeseries in memory at a time
        ts = pd.read_parquet(e.run.folder / TIMESERIES_FILE, columns=None if e.prefix in robots else list(_PLOTTED))
        color = PALETTE[values.index(e.value) % len(PALETTE)]
        for part in _compare_plots(Frame(ts), e.prefix, e.name, color, e.run.config.seed):
            send(rec, part)
        if e.prefix in robots:  # at 50 Hz: a quarter of the data, the viewer loads it sooner
            for part in run_parts(e.run.config, ts.iloc[::ROBOT_EVERY].reset_index(drop=True), None, e.prefix, plots=False):
                send(rec, part)
    rec.disconnect()


def _experiment(folder: Path) -> str:
    try:
        return json.loads((folder / SUMMARY_FILE).read_text()).get("experiment") or folder.parent.name
    except (OSError, ValueError):
        return folder.parent.name


def _compare_plots(ts: Frame, prefix: str, name: str, rgb: tuple[int, int, int], seed: int) -> Iterator[Static | Temporal]:
    """Roll and pitch [deg] and forward velocity [m/s] of one run, one series each, named after the run."""
    time = time_column(ts["t_s"])
    shade = 1.0 - 0.12 * (seed % 5)  # the seeds of one controller in shades of its colour
    color = tuple(int(c * shade) for c in rgb)
    for group, values in (("roll", DEG * ts["roll_rad"]), ("pitch", DEG * ts["pitch_rad"]),
                          ("velocity", ts["vel_heading_x_mps"])):  # fmt: skip
        entity = plot_path(group, prefix)
        yield Static(entity, (rr.SeriesLines(names=[name], colors=[color], widths=[1.2]),))
        yield Temporal(entity, time, rr.Scalars.columns(scalars=np.asarray(values)))
