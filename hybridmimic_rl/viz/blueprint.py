"""Rerun (0.41) blueprint for a ``play.py`` recording: the 3-D scene next to the paper's plots.

Layout (entity paths from :mod:`hybridmimic_rl.viz.rerun_log`)::

    +----------------------+-----------------+-----------------+
    |                      | GRF left        | GRF right       |   sim vs F*            (Fig. 4)
    |   3-D: world/        | contact left    | contact right   |   sigmoid(w) vs sim    (Fig. 4)
    |   robot + reference  | knee left       | knee right      |   u_FF, u_ref, u       (Fig. 5)
    +----------------------+-----------------+-----------------+

Save it next to a recording and open both::

    python -c "from hybridmimic_rl.viz.blueprint import save_play_blueprint as s
    s('T1-Walk-Hybrid-Play', 'play.rbl')"
    rerun play.rrd play.rbl
"""

from __future__ import annotations

from pathlib import Path

import rerun.blueprint as rrb

from hybridmimic_rl.viz.rerun_log import FEET

PLOT_GROUPS: tuple[tuple[str, str], ...] = (
    ("grf", "vertical GRF [N]"),
    ("contact", "contact"),
    ("knee", "knee torque [Nm]"),
)


def scene_view(
    origin: str = "world",
    track: str | None = "world/robot/Trunk",
    eye_position: tuple[float, float, float] = (1.3, -1.9, 1.0),
    look_target: tuple[float, float, float] = (0.0, 0.0, 0.45),
) -> rrb.Spatial3DView:
    """3-D view of robot, reference ghost and base paths, seen from ``eye_position`` [m] (world frame);
    the eye follows ``track`` when given."""
    eye = rrb.EyeControls3D(position=eye_position, look_target=look_target, tracking_entity=track)
    return rrb.Spatial3DView(origin=origin, name="robot (grey) vs reference (green)", eye_controls=eye)


def plot_view(group: str, foot: str, title: str) -> rrb.TimeSeriesView:
    """Time series of every ``plots/<group>/<foot>/*`` series."""
    if foot not in FEET:
        raise ValueError(f"viz.blueprint: foot must be one of {FEET}, got {foot!r}")
    return rrb.TimeSeriesView(origin=f"plots/{group}/{foot}", name=f"{title} - {foot}")


def play_blueprint(plot_share: float = 1.4) -> rrb.Blueprint:
    """3-D scene left, a (group x foot) grid of plots right; side panels collapsed."""
    if plot_share <= 0:
        raise ValueError(f"viz.blueprint: plot_share must be > 0, got {plot_share}")
    plots = rrb.Grid(
        *[plot_view(g, f, t) for g, t in PLOT_GROUPS for f in FEET],
        grid_columns=len(FEET),
    )
    return rrb.Blueprint(
        rrb.Horizontal(scene_view(), plots, column_shares=[1.0, plot_share]),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline="time"),
        collapse_panels=False,
    )


def save_play_blueprint(task: str, path: str | Path) -> Path:
    """Write the blueprint as ``.rbl`` for the application id ``play.py`` uses (``hybridmimic_<task>``)."""
    path = Path(path)
    if path.suffix != ".rbl":
        raise ValueError(f"viz.blueprint: blueprint file must end in .rbl, got {path}")
    path.parent.mkdir(parents=True, exist_ok=True)
    play_blueprint().save(f"hybridmimic_{task}", str(path))
    return path
