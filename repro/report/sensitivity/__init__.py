"""Sensitivity sections of the report (issue 7): what the paper leaves unstated, and a robustness map.

One small function per section. Each reads its experiments' summaries from the run store, computes
means with 95 % bootstrap CIs (repro.report.stats), draws one figure, writes one table and fills a
finding template with numbers computed from the runs (the words are fixed here, the numbers are not).
A section whose runs are missing is not drawn: it names the command that makes them.

Speed and roll RMS are averaged over the runs that did not fall (a fallen run's statistics window
ends at the fall); fall rates over all runs.

The package: `common` (the experiments of each section, the Section record, shared helpers), one module
per group of sections (`feet`, `gains`, `terrain`, `gaits`) and `assembly` (build, save, markdown).
"""

import matplotlib

matplotlib.use("Agg")  # before any submodule imports pyplot

from repro.report.sensitivity.assembly import build_sensitivity, findings_markdown, sections_markdown  # noqa: E402
from repro.report.sensitivity.common import EXPERIMENTS, SECTIONS  # noqa: E402
from repro.report.sensitivity.feet import foot_shape, robustness_map  # noqa: E402
from repro.report.sensitivity.gains import gain_sensitivity, gains, mass_model, roll_gains  # noqa: E402
from repro.report.sensitivity.gaits import pace_gait, stop_time  # noqa: E402
from repro.report.sensitivity.terrain import terrain_scale  # noqa: E402

__all__ = [
    "EXPERIMENTS", "SECTIONS", "build_sensitivity", "findings_markdown", "foot_shape", "gain_sensitivity", "gains",
    "mass_model", "pace_gait", "robustness_map", "roll_gains", "sections_markdown", "stop_time", "terrain_scale",
]
