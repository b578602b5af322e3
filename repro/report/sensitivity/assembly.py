"""The sensitivity part of the report: build every section, save its figure and table, and write the
findings table and the sections' markdown."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import matplotlib.pyplot as plt
import pandas as pd

from repro.report import figures as F
from repro.report.data import Missing, RunsData, load_runs
from repro.report.sensitivity.common import EXPERIMENTS, SECTIONS, Section, SensitivityResult
from repro.report.sensitivity.feet import foot_shape, robustness_map
from repro.report.sensitivity.gains import gain_sensitivity, mass_model, roll_gains
from repro.report.sensitivity.gaits import pace_gait, stop_time
from repro.report.sensitivity.protocol import contact_model, latency, push_recovery
from repro.report.sensitivity.terrain import terrain_scale
from repro.report.sensitivity.engine import engine_comparison
from repro.report.sensitivity.physics import physics_sensitivity
from repro.report.sensitivity.tuning import tuning
from repro.report.tables import md_table, write_table

BUILDERS: tuple[Callable[[RunsData], Section], ...] = (
    foot_shape, stop_time, roll_gains, mass_model, terrain_scale, gain_sensitivity, robustness_map, pace_gait,
    push_recovery, contact_model, latency, physics_sensitivity, engine_comparison, tuning,
)


def _command(exp: str, runs_dir: Path) -> str:
    return f"repro run {exp} --out {runs_dir}"


def build_sensitivity(runs_dir: Path, fig_dir: Path, tab_dir: Path) -> SensitivityResult:
    """Load the sensitivity experiments, build every section, save figures and tables."""
    runs_dir = Path(runs_dir)
    data = load_runs(runs_dir, EXPERIMENTS)
    commands = {exp: _command(SECTIONS[sec][0], runs_dir) for sec, (_, exps) in SECTIONS.items() for exp in exps}
    res = SensitivityResult([], data, commands)
    have = set(data.summaries)
    for build in BUILDERS:
        sec = build(data)
        _, exps = SECTIONS[sec.key]
        sec.missing = [e for e in exps if e not in have]
        cmd = _command(sec.experiment, runs_dir)
        if sec.missing:
            res.missing.append(Missing(f"no runs of {', '.join(f'`{e}`' for e in sec.missing)} in {runs_dir}",
                                       f"the {sec.key} section", cmd))
        name = f"sens_{sec.key.replace('-', '_')}"
        fr = sec.figure
        fname = fr.name if fr is not None else f"fig_sens_{sec.key.replace('-', '_')}"
        if fr is not None and fr.fig is not None:
            res.written += F.save(fr.fig, fig_dir, fname)
            res.figures.append(fname)
            plt.close(fr.fig)
        else:
            for ext in ("png", "svg"):
                (Path(fig_dir) / f"{fname}.{ext}").unlink(missing_ok=True)
        if sec.table is not None:
            res.written += write_table(sec.table[0], sec.table[1], Path(tab_dir), name)
        else:
            for ext in ("csv", "md"):
                (Path(tab_dir) / f"{name}.{ext}").unlink(missing_ok=True)
        res.sections.append(sec)
    # only the sensitivity-specific missing lines; stop-time is also one of the report's own experiments
    return res


def _anchor(sec: Section) -> str:
    return sec.key


def findings_markdown(res: SensitivityResult) -> tuple[pd.DataFrame, str]:
    """One row per section: what the result depends on, with the numbers from the runs."""
    rows, body = [], []
    for i, sec in enumerate(res.sections, 1):
        cmd = res.commands.get(sec.experiment, f"repro run {sec.experiment}")
        text = sec.finding if sec.has_data and sec.finding else f"no data: `{cmd}`"
        if sec.has_data and sec.missing:
            text += f" (incomplete: no runs of {', '.join(sec.missing)}; `{cmd}`)"
        rows.append({"item": i, "section": sec.key, "experiment": sec.experiment, "finding": text,
                     **{f"n_{k}": v for k, v in sec.numbers.items()}})
        body.append([str(i), f"[{sec.title}](#{_anchor(sec)})", f"`{sec.experiment}`", text])
    return pd.DataFrame(rows), md_table(["#", "what the paper leaves unstated", "experiment", "finding (from the runs)"],
                                   body, ["l"] * 4)


def sections_markdown(res: SensitivityResult) -> str:
    md = ["## Sensitivity: what the results depend on\n",
          "Experiments on what the paper leaves unstated (issue 7); all of them: `repro run sensitivity`. Speed and "
          "roll RMS are means over the runs that did not fall; fall rates over all runs; 95 % bootstrap CIs over "
          "seeds.\n"]
    for sec in res.sections:
        cmd = res.commands.get(sec.experiment, f"repro run {sec.experiment}")
        md.append(f'<a id="{_anchor(sec)}"></a>\n\n### {sec.title}\n')
        n = sum(len(res.data.summary(e)) for e in SECTIONS[sec.key][1])
        md.append(f"Experiment `{sec.experiment}` ({n} usable runs; `{cmd}`).\n")
        if not sec.has_data:
            md.append(f"_not built: no runs of {', '.join(f'`{m}`' for m in sec.missing) or f'`{sec.experiment}`'}; "
                      f"make them with `{cmd}`_\n")
            continue
        if sec.missing:
            md.append(f"_incomplete: no runs of {', '.join(f'`{m}`' for m in sec.missing)} (`{cmd}`)_\n")
        md.append(f"**Finding.** {sec.finding}\n")
        fr = sec.figure
        if fr is not None and fr.fig is not None:
            md.append(f"![{fr.title}](figures/{fr.name}.png)\n\n{fr.caption} ([SVG](figures/{fr.name}.svg))\n")
        name = f"sens_{sec.key.replace('-', '_')}"
        md.append(sec.table[1])
        md.append(f"CSV: [tables/{name}.csv](tables/{name}.csv)\n")
        md += [f"- note: {x}" for x in sec.notes]
    return "\n".join(md) + "\n"
