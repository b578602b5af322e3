"""build_report: read a run store, draw what can be drawn, evaluate the claims, write REPORT.md.

Simulates nothing. Missing experiments are listed with the command that makes them. The output
depends only on the runs (and the code): no timestamps, the date comes from the runs' provenance,
bootstrap CIs use a fixed seed, SVGs are written without dates and with a fixed id salt.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib.pyplot as plt

from repro.config.files import PROJECT_ROOT
from repro.report import figures as F
from repro.report.claims import (
    FOOT_AXIS, FOOT_EXPERIMENT, PUSH_EXPERIMENT, VERDICTS, ClaimResult, evaluate_by_foot, evaluate_claims,
    evaluate_under_pushes, load_claims,
)  # fmt: skip
from repro.report.data import EXPERIMENTS, Missing, RunsData, load_runs, run_command
from repro.report.sensitivity import build_sensitivity, findings_markdown, sections_markdown
from repro.report.sensitivity.common import experiment_config, push_words
from repro.report.tables import (
    claims_by_case_table, claims_by_foot_table, claims_table, comparison_table, stop_time_table, sweep_table, write_table,
)

DEFAULT_CLAIMS = PROJECT_ROOT / "reports" / "claims.yaml"
FIGURE_NAMES = ("fig4_swing_trajectory", "fig5_snapshots", "fig6_orientation_velocity", "fig_terrain_sweep")


@dataclass
class ReportResult:
    report: Path
    written: list[Path] = field(default_factory=list)
    missing: list[Missing] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    claims: list[ClaimResult] = field(default_factory=list)
    claims_by_foot: list[tuple[float, list[ClaimResult]]] = field(default_factory=list)
    claims_under_pushes: list[tuple[str, list[ClaimResult]]] = field(default_factory=list)
    figures: list[str] = field(default_factory=list)


def _esc(s: object) -> str:
    return " ".join(str(s).split()).replace("|", "\\|")


def _assumptions_md() -> str:
    from repro.assumptions import ASSUMPTIONS

    lines = ["| key | topic | our value | the paper | why |", "| :--- | :--- | :--- | :--- | :--- |"]
    lines += [f"| {a.key} | {_esc(a.topic)} | {_esc(a.value)} | {_esc(a.paper)} | {_esc(a.reason)} |" for a in ASSUMPTIONS]
    return "\n".join(lines) + "\n"


def _provenance_md(data: RunsData) -> str:
    prov = data.provenance
    lines = []
    for exp in EXPERIMENTS:
        df = data.summary(exp)
        bad = data.excluded.get(exp)
        if len(df) or bad is not None:
            n_bad = 0 if bad is None else len(bad)
            falls = int(df.fell.astype(bool).sum()) if len(df) else 0
            lines.append(f"- `{exp}`: {len(df) + n_bad} runs ({len(df) - falls} ok, {falls} fell, {n_bad} excluded)")
    if not prov:
        return "\n".join(lines + ["- no provenance.json found in the runs"]) + "\n"

    def values(key: str) -> str:
        c = Counter(str(p.get(key)) for p in prov)
        return ", ".join(f"`{v}`" + (f" ({n} runs)" if len(c) > 1 else "") for v, n in sorted(c.items()))

    dates = sorted(str(p.get("started_utc", ""))[:10] for p in prov if p.get("started_utc"))
    date = (dates[0] if dates[0] == dates[-1] else f"{dates[0]} to {dates[-1]}") if dates else "unknown"
    dirty = sum(1 for p in prov if p.get("git_dirty"))
    lines += [
        f"- runs simulated (UTC): {date}",
        f"- git commit of the runs: {values('git_commit')}" + (f"; {dirty} run(s) from a tree with uncommitted changes" if dirty else ""),
        f"- simulation code version: {values('code_version')}",
        f"- repro {values('repro')}, MuJoCo {values('mujoco')}, dm_control {values('dm_control')}, "
        f"numpy {values('numpy')}, Python {values('python')}",
        f"- platform: {values('platform')}",
    ]  # fmt: skip
    return "\n".join(lines) + "\n"


def _comparison_foot() -> str:
    """The foot half-width of the controller comparison's runs (its file, the schema default if it sets none)."""
    exp = experiment_config("controller-comparison")
    return f"{exp.base.robot.foot.half_width:g}" if exp is not None else "?"


def _push_protocol() -> str:
    """'10 s on flat ground, one push: a constant force ...': the push experiment's base run."""
    exp = experiment_config(PUSH_EXPERIMENT)
    if exp is None:
        return "one push"
    ground = exp.base.terrain.kind if hasattr(exp.base.terrain, "kind") else str(exp.base.terrain)
    return f"{exp.base.duration:g} s on {ground} ground, one push: {push_words(PUSH_EXPERIMENT)}"


def _figure_md(fr: F.FigureResult | None, name: str, why_missing: str) -> str:
    if fr is None or fr.fig is None:
        notes = (fr.notes if fr is not None else []) or [why_missing]
        return "\n".join(f"_{n}_" for n in notes) + "\n"
    md = f"![{fr.title}](figures/{fr.name}.png)\n\n{fr.caption} ([SVG](figures/{fr.name}.svg))\n"
    if fr.notes:
        md += "\n" + "\n".join(f"- note: {n}" for n in fr.notes) + "\n"
    return md


def build_report(runs_dir: Path, out_dir: Path, claims_path: Path | None = None) -> ReportResult:
    runs_dir, out_dir = Path(runs_dir), Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    fig_dir, tab_dir = out_dir / "figures", out_dir / "tables"
    data = load_runs(runs_dir)
    result = ReportResult(report=out_dir / "REPORT.md", missing=list(data.missing), notes=list(data.notes))
    commands = {exp: run_command(exp, runs_dir) for exp in EXPERIMENTS}
    versions = sorted({str(p.get("code_version")) for p in data.provenance})
    if len(versions) > 1:
        result.notes.append(f"the runs come from {len(versions)} versions of the simulation code ({', '.join(versions)}); "
                            "see Provenance — numbers from different experiments may not be comparable")

    # Figures
    make = {
        "fig4_swing_trajectory": lambda: F.fig4_swing(data),
        "fig5_snapshots": lambda: F.fig5_snapshots(data),
        "fig6_orientation_velocity": lambda: F.fig6_orientation(data),
        "fig_terrain_sweep": lambda: F.fig_sweep(data),
    }
    drawn: dict[str, F.FigureResult | None] = {}
    for name in FIGURE_NAMES:
        fr = make[name]()
        drawn[name] = fr
        if fr is not None and fr.fig is not None:
            result.written += F.save(fr.fig, fig_dir, name)
            result.figures.append(name)
            plt.close(fr.fig)
        else:
            for ext in ("png", "svg"):  # a stale figure from an earlier build must not be shown as current
                (fig_dir / f"{name}.{ext}").unlink(missing_ok=True)
        if fr is not None:
            result.notes += fr.notes

    # Tables and claims
    sections: dict[str, str] = {}
    for name, made in (("comparison", comparison_table(data)), ("terrain_sweep", sweep_table(data)),
                       ("stop_time", stop_time_table(data))):
        if made is None:
            for ext in ("csv", "md"):
                (tab_dir / f"{name}.{ext}").unlink(missing_ok=True)
            continue
        df, md = made
        result.written += write_table(df, md, tab_dir, name)
        sections[name] = md
    sens = build_sensitivity(runs_dir, fig_dir, tab_dir)  # issue 7: figures, tables, findings
    result.written += sens.written
    result.figures += sens.figures
    result.missing += [m for m in sens.missing if m.command not in {x.command for x in result.missing}]
    result.notes += [n for n in sens.data.notes if n not in result.notes]
    fdf, fmd = findings_markdown(sens)
    result.written += write_table(fdf, fmd, tab_dir, "findings")
    claims_path = Path(claims_path) if claims_path else DEFAULT_CLAIMS
    claims = load_claims(claims_path)
    summaries, all_commands = {**sens.summaries, **data.summaries}, {**sens.commands, **commands}
    result.claims = evaluate_claims(claims, summaries, all_commands)
    cdf, cmd = claims_table(result.claims)
    result.written += write_table(cdf, cmd, tab_dir, "claims")
    result.claims_by_foot = evaluate_by_foot(claims, summaries, all_commands)
    fdf_w, fmd_w = claims_by_foot_table(result.claims_by_foot)
    result.written += write_table(fdf_w, fmd_w, tab_dir, "claims_by_foot")
    result.claims_under_pushes = evaluate_under_pushes(claims, summaries, all_commands)
    pdf_p, pmd_p = claims_by_case_table(result.claims_under_pushes, "push")
    result.written += write_table(pdf_p, pmd_p, tab_dir, "claims_under_pushes")

    # REPORT.md
    verdicts = Counter(c.verdict for c in result.claims)
    order = VERDICTS
    md = [
        "# Reproduction report: Sun, “A Combined Cycloid Foot Trajectory and Virtual Model Control for "
        "Quadruped Robots”\n",
        f"Built by `repro report` from the run store `{runs_dir}` (nothing simulated for this report). "
        "Statistics: the tables and figures give the mean over seeds with a 95 % percentile-bootstrap CI "
        "(10 000 resamples, fixed seed) and, in the figures, every run as a dot; the claims use small-n "
        "intervals (see Claims); "
        "the statistics window of each run starts after its `stats_start` (one gait cycle).\n",
        "Claims: " + ", ".join(f"{verdicts[v]} {v}" for v in order if verdicts[v]) + ".\n",
    ]
    if result.missing:
        md.append("## Missing runs\n")
        md += [f"- {m.line()}" for m in result.missing]
        md.append("")
    if result.notes:
        md += ["## Notes on the data\n"] + [f"- {n}" for n in result.notes] + [""]
    md += ["## Claims\n", f"Evaluated from `{claims_path.name}` by the one rule of `repro/report/claims.py`. "
           "Each check has an effect with a 95 % interval: for two groups the mean difference a − b, paired by "
           "seed (every controller sees the same randomized conditions per seed) with a Student-t interval, or "
           "Welch's interval where the runs do not pair; fall rates with score intervals (Wilson, Newcombe). "
           "Each check has a margin fixed in the claims file before the runs, with its reason. **supported**: "
           "the interval lies entirely beyond the margin on the claimed side; **refuted**: entirely on the other "
           "side (the opposite, or an effect smaller than the margin; for `similar`, entirely outside the band); "
           "**inconclusive**: the interval straddles the margin. n: pairs, or runs of a vs b.\n", cmd]
    md += ["### Verdict by foot half-width\n", f"The headline claims (those with checks on "
           f"`controller-comparison`) evaluated by the same rule on the `{FOOT_EXPERIMENT}` runs at each "
           f"`{FOOT_AXIS.removeprefix('axis_')}` (the comparison itself uses {_comparison_foot()} m, assumption "
           "A-foot). Each "
           "cell: the claim's verdict, then the effect [95 % interval] and n of its check(s). CSV: "
           "[tables/claims_by_foot.csv](tables/claims_by_foot.csv)\n", fmd_w]
    md += ["### Verdict under pushes\n", f"The flat-ground headline claims evaluated by the same rule on the "
           f"`{PUSH_EXPERIMENT}` runs ({_push_protocol()}, the same per seed at every impulse), per push direction "
           "and impulse; 0 N s is the same protocol without a push. CSV: "
           "[tables/claims_under_pushes.csv](tables/claims_under_pushes.csv)\n", pmd_p]
    md += ["### Findings: what the results depend on\n", "One row per sensitivity experiment (details in "
           "[Sensitivity](#sensitivity-what-the-results-depend-on)); the numbers are computed from the runs.\n", fmd]
    md += ["## Fig. 4 — swing foot trajectory\n", _figure_md(drawn["fig4_swing_trajectory"], "fig4", "")]
    md += ["## Fig. 5 — snapshots\n",
           _figure_md(drawn["fig5_snapshots"], "fig5", f"not drawn: no `controller-comparison` runs "
                      f"(`{commands['controller-comparison']}`)")]  # fmt: skip
    md += ["## Fig. 6 — body orientation and forward velocity\n",
           _figure_md(drawn["fig6_orientation_velocity"], "fig6", f"not drawn: no `controller-comparison` runs "
                      f"(`{commands['controller-comparison']}`)")]  # fmt: skip
    md += ["## Terrain-height sweep\n",
           _figure_md(drawn["fig_terrain_sweep"], "sweep", f"not drawn: no `terrain-sweep` runs "
                      f"(`{commands['terrain-sweep']}`)")]  # fmt: skip
    md.append("## Tables\n")
    md.append("### Controller comparison (flat and uneven terrain)\n")
    md.append(sections.get("comparison", f"_no `controller-comparison` runs (`{commands['controller-comparison']}`)_\n"))
    md.append("CSV: [tables/comparison.csv](tables/comparison.csv)\n")
    md.append("### Terrain-height sweep\n")
    md.append(sections.get("terrain_sweep", f"_no `terrain-sweep` runs (`{commands['terrain-sweep']}`)_\n"))
    md.append("CSV: [tables/terrain_sweep.csv](tables/terrain_sweep.csv)\n")
    md.append("### Stop time (Sec. 3.3): proposed controller on flat ground against μ\n")
    md.append(sections.get("stop_time", f"_no `stop-time` runs (`{commands['stop-time']}`)_\n"))
    if "stop_time" in sections:
        md.append("CSV: [tables/stop_time.csv](tables/stop_time.csv)\n")
    md.append(sections_markdown(sens))
    md += ["## Assumptions register\n", "Every value the paper leaves out, from `repro.assumptions.ASSUMPTIONS`.\n",
           _assumptions_md()]
    md += ["## Provenance\n", _provenance_md(data)]
    result.report.write_text("\n".join(md), encoding="utf-8")
    result.written.append(result.report)
    return result
