"""The default blueprint of a recording: which views the viewer opens, and what each shows."""

from __future__ import annotations

import rerun.blueprint as rrb

from repro.record.scene import WORLD
from repro.record.series import plot_path


def default_blueprint(path_min: tuple[float, float] = (0.0, 0.0), path_max: tuple[float, float] = (1.0, 0.0)) -> rrb.Blueprint:
    """3D view beside the Fig. 6 quantities (attitude, forward velocity), joints and gait in tabs.

    The 3D eye looks at the trunk's path (x, y bounds) from the right side and above, far enough to
    see all of it (a tracking eye would zoom onto the trunk's bounding box and lose the terrain).
    """

    def series(name: str, *groups: str) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(name=name, contents=[plot_path(g) for g in groups])

    (x0, y0), (x1, y1) = path_min, path_max
    span = max(x1 - x0, y1 - y0, 1.0)
    centre = (0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.3)
    eye = (centre[0] - 0.15 * span, centre[1] - 0.8 * span - 1.5, 0.35 * span + 1.0)
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(
                name="robot", origin=WORLD, eye_controls=rrb.EyeControls3D(position=eye, look_target=centre)
            ),
            rrb.Vertical(
                series("Fig. 6: roll, pitch, yaw [deg]", "attitude"),
                series("Fig. 6: forward velocity [m/s]", "velocity"),
                rrb.Tabs(
                    series("joint angles [rad]", "joints/q"),
                    series("joint torques [N m]", "joints/tau"),
                    series("gait phase", "legs/phase"),
                    series("contact", "legs/contact"),
                    series("trunk height [m]", "trunk_height"),
                    series("virtual wrench (eq. 23)", "vmc_wrench"),
                    name="joints and gait",
                ),
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(state="expanded"),
        collapse_panels=True,
    )
