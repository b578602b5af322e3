"""The default blueprints: which views the viewer opens, and what each shows.

A run's recording (`default_blueprint`): the 3D view following the trunk (the whole path in a second
tab), beside roll, pitch and forward velocity (Fig. 6) in degrees and m/s, the gait diagram, and a few
tabs. A comparison of runs (`comparison_blueprint`): per group of runs (e.g. per terrain) a tab with
one 3D view per controller side by side, over plots in which every run of the group is a series.

The blueprint goes to `RecordingStream.save(path, default_blueprint=...)`, which writes it into the
file before any of the recording's data: the viewer then applies it on every load.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import rerun.blueprint as rrb

from repro.record.scene import ARROW_SCALES, FOLLOW_CAMERA, WORLD
from repro.record.series import GAIT, GAIT_LANES, TIMELINE, plot_path

_COLOR_NAMES = {"LF": "red", "RF": "blue", "LH": "yellow", "RH": "green"}  # series.LEG_RGB
GAIT_WINDOW_S = (-2.5, 0.5)  # the gait diagram shows this window around the time cursor


def follow_eye(prefix: str = "") -> rrb.EyeControls3D:
    """The eye of the follow camera (`scene.camera_parts`): it takes over the camera's pose at every step."""
    return rrb.EyeControls3D(kind=rrb.Eye3DKind.Orbital, tracking_entity=f"/{prefix}{FOLLOW_CAMERA}")


def path_eye(path_min: tuple[float, float], path_max: tuple[float, float]) -> rrb.EyeControls3D:
    """A fixed eye that sees the whole trunk path (x, y bounds) from the right side and above."""
    (x0, y0), (x1, y1) = path_min, path_max
    span = max(x1 - x0, y1 - y0, 1.0)
    centre = (0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.3)
    eye = (centre[0] - 0.15 * span, centre[1] - 0.8 * span - 1.5, 0.35 * span + 1.0)
    return rrb.EyeControls3D(kind=rrb.Eye3DKind.Orbital, position=eye, look_target=centre)


def _series(name: str, *entities: str, legend: bool = False, **kwargs) -> rrb.TimeSeriesView:
    return rrb.TimeSeriesView(name=name, contents=list(entities), plot_legend=rrb.PlotLegend(visible=legend), **kwargs)


def gait_view(prefix: str = "") -> rrb.TimeSeriesView:
    lanes = ", ".join(f"{leg} {lane:g} {_COLOR_NAMES[leg]}" for leg, lane in GAIT_LANES.items())
    lo, hi = GAIT_WINDOW_S
    window = rrb.VisibleTimeRange(TIMELINE, start=rrb.TimeRangeBoundary.cursor_relative(seconds=lo),
                                  end=rrb.TimeRangeBoundary.cursor_relative(seconds=hi))  # fmt: skip
    return _series(f"gait: stance per leg ({lanes})", f"{prefix}{GAIT}/**", time_ranges=[window],
                   axis_y=rrb.ScalarAxis(range=(0.5, len(GAIT_LANES) + 0.5), zoom_lock=True))  # fmt: skip


@functools.lru_cache(maxsize=32)
def default_blueprint(path_min: tuple[float, float] = (0.0, 0.0), path_max: tuple[float, float] = (1.0, 0.0),
                      contours_m: float | None = None) -> rrb.Blueprint:  # fmt: skip
    """3D view (following the trunk, or the whole path) beside roll, pitch, forward velocity, the gait
    diagram, and joints, torques, height, yaw and the virtual wrench in tabs. The 3D view's name states
    the arrows' scales (and the contour lines' step, `contours_m`, on uneven ground). Kept for runs with
    the same arguments (~2 ms to build; `run_blueprint` rounds the path's bounds)."""
    note = f"arrows: {ARROW_SCALES}" + (f" · contours every {1000 * contours_m:g} mm" if contours_m else "")
    p = plot_path
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Tabs(
                rrb.Spatial3DView(name=f"robot (follow camera) · {note}", origin=WORLD, eye_controls=follow_eye()),
                rrb.Spatial3DView(name="whole path", origin=WORLD, contents=["+ $origin/**", f"- /{FOLLOW_CAMERA}"],
                                  eye_controls=path_eye(path_min, path_max)),
            ),
            rrb.Vertical(
                _series("Fig. 6: roll [deg]", p("roll")),
                _series("Fig. 6: pitch [deg]", p("pitch")),
                _series("Fig. 6: forward velocity (blue), target (grey) [m/s]", p("velocity")),
                gait_view(),
                rrb.Tabs(
                    _series("joints [deg]", p("joints/q")),
                    _series("torques [N m]", p("joints/tau")),
                    _series("height [m]", p("trunk_height")),
                    _series("yaw [deg]", p("yaw")),
                    _series("wrench [N, N m]", p("vmc/force"), p("vmc/torque")),
                ),
                row_shares=[1, 1, 1, 1, 1.3],
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(state="collapsed"),
        collapse_panels=True,
    )


def comparison_blueprint(groups: Sequence[tuple[str, Sequence[tuple[str, str]], Sequence[str]]], colors_note: str) -> rrb.Blueprint:
    """groups: (tab name, [(3D view name, run prefix)], [prefixes of every run in the tab]).

    Each tab: the runs' robots side by side (one following 3D view each) over roll, pitch and forward
    velocity with every run of the tab as a series (named after what differs, coloured by controller)."""
    tabs = []
    for name, robots, prefixes in groups:
        def plots(group: str) -> list[str]:
            return [plot_path(group, p) for p in prefixes]

        views = [rrb.Spatial3DView(name=view, origin=f"{prefix}{WORLD}", eye_controls=follow_eye(prefix))
                 for view, prefix in robots]  # fmt: skip
        tabs.append(rrb.Vertical(
            rrb.Horizontal(*views),
            rrb.Horizontal(
                _series(f"roll [deg] {colors_note}", *plots("roll")),
                _series("pitch [deg]", *plots("pitch")),
                _series("forward velocity [m/s]", *plots("velocity")),
            ),
            row_shares=[3, 2],
            name=name,
        ))  # fmt: skip
    return rrb.Blueprint(rrb.Tabs(*tabs), rrb.TimePanel(state="collapsed"), collapse_panels=True)

