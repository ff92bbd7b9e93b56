"""Learning curves of joined training runs and the time-to-threshold helper (docs/RESULTS.md).

``python scripts/plot_results.py RUN_DIR [RUN_DIR ...] --out docs/img/results/ [--smooth N]
[--time-to "COL>VALUE" ...] [--track REPORT.json ...]``

Reads each run folder's ``metrics.csv`` and ``run.json`` (:mod:`hybridmimic_rl.rl.chunks`) and
writes PNGs, every run overlaid, each figure against env steps and against training wall-clock
minutes (the runner's ``tot_time``: collection + update, without the env build / kernel compile);
dotted vertical lines mark where a run's chunks were joined (a resumed device call starts):

* ``curves_env_steps.png`` / ``curves_wall.png``: episode length (s), tracking reward per step
  (the six tracking terms), falls per 1000 env steps, mean step reward;
* ``hybrid_terms_env_steps.png`` / ``hybrid_terms_wall.png`` (runs that log them): the HybridMimic
  reward terms per step — GRF, contact state, torque limit, centroidal acceleration (linear,
  angular) — and the action std;
* ``success_wall.png`` (with ``--track``): success rate of :mod:`hybridmimic_rl.eval.track`
  reports (spread start phases and from phase 0) against the training wall time of their
  checkpoints, one line per task.

``--smooth N`` plots (and crosses thresholds on) the trailing mean over N iterations, so a crossing
uses only iterations up to it. ``--time-to "falls_per_1k_steps<2"`` prints per run the first
training wall time (and env steps) at which the column crosses the value; with ``--track``
``--time-to "success_rate>0.9"`` works on the reports' success rates.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from hybridmimic_rl.eval.preflight import EvalParser, check_count, check_out_dir
from hybridmimic_rl.rl.preflight import InputError, fail
from hybridmimic_rl.rl.run_metrics import EventsError, read_csv

MAIN_PANELS: tuple[tuple[str, str], ...] = (
    ("mean_episode_length_s", "episode length (s)"),
    ("tracking_per_step", "tracking reward per step"),
    ("falls_per_1k_steps", "falls per 1000 env steps"),
    ("mean_step_reward", "mean step reward"),
)
HYBRID_PANELS: tuple[tuple[str, str], ...] = (
    ("reward_grf", "GRF reward (F_sim vs F*)"),
    ("reward_contact_state", "contact-state reward"),
    ("reward_torque_limit", "torque-limit reward"),
    ("reward_centroidal_acc_lin", "centroidal acc. reward (linear)"),
    ("reward_centroidal_acc_ang", "centroidal acc. reward (angular)"),
    ("action_std", "action std"),
)
X_AXES = {
    "env_steps": ("env_steps", 1e-6, "env steps (millions)"),
    "wall": ("wall_s", 1 / 60, "training wall (min)"),
}


X_COLUMNS = ("chunk", "env_steps", "wall_s")  # every run's metrics.csv needs these to be plotted


class PlotError(InputError):
    """A run folder, report or option that cannot be plotted; the message names it."""


def load_run(run_dir: str | Path) -> dict:
    """``{"label", "task", "variant", "metrics": {column: np.ndarray}}`` of a joined run folder; a
    folder without a readable run.json, or a metrics.csv without rows or without the x-axis columns
    (:data:`X_COLUMNS`), is a :class:`PlotError`."""
    run_dir = Path(run_dir)
    meta_path = run_dir / "run.json"
    if not meta_path.is_file():
        raise PlotError(f"{meta_path} not found (join a chunk into {run_dir} first)")
    try:
        meta = json.loads(meta_path.read_text())
        if not isinstance(meta, dict):
            raise ValueError(f"a JSON {type(meta).__name__}, not an object")
        cols = read_csv(run_dir / "metrics.csv")
    except EventsError as e:
        raise PlotError(str(e)) from None
    except (OSError, ValueError) as e:  # not JSON, a cell that is not a number
        raise PlotError(f"{run_dir}: run.json / metrics.csv cannot be read: {e}") from None
    missing = [c for c in X_COLUMNS if c not in cols]
    if missing or not cols.get("iteration", cols.get("chunk")):
        what = f"lacks the columns {missing}" if missing else "has no rows"
        raise PlotError(f"{run_dir / 'metrics.csv'} {what} (`python -m hybridmimic_rl.rl.chunks rebuild`)")
    return {
        "label": f"{meta.get('run', run_dir.name)} ({meta.get('task', '?')})",
        "task": meta.get("task"),
        "variant": meta.get("variant"),
        "metrics": {k: np.asarray(v, dtype=float) for k, v in cols.items()},
    }


def trailing_mean(y: np.ndarray, n: int) -> np.ndarray:
    """Mean of the last ``n`` finite values up to each index (NaN until one is finite)."""
    if n <= 1:
        return y
    out = np.full_like(y, np.nan)
    for i in range(len(y)):
        w = y[max(0, i - n + 1) : i + 1]
        w = w[np.isfinite(w)]
        if w.size:
            out[i] = w.mean()
    return out


def time_to(x: np.ndarray, y: np.ndarray, threshold: float, above: bool = True) -> float | None:
    """The first ``x`` at which ``y`` reaches the threshold (``>=`` when ``above``, else ``<=``);
    NaN values never count; None if it never does."""
    hit = (y >= threshold) if above else (y <= threshold)
    hit &= np.isfinite(y)
    return float(x[np.argmax(hit)]) if hit.any() else None


def parse_condition(text: str) -> tuple[str, bool, float]:
    """``"falls_per_1k_steps<2"`` -> ``("falls_per_1k_steps", False, 2.0)``; the value must be a
    finite number."""
    m = re.fullmatch(r"\s*([A-Za-z0-9_]+)\s*([<>])\s*([-+0-9.eE]+)\s*", text)
    try:
        value = float(m.group(3)) if m else math.nan
    except ValueError:
        value = math.nan
    if not m or not math.isfinite(value):
        raise PlotError(f"--time-to {text!r}: expected COLUMN>VALUE or COLUMN<VALUE with a finite number")
    return m.group(1), m.group(2) == ">", value


def plot_panels(runs: list[dict], panels, x_axis: str, smooth: int, path: Path, title: str) -> Path | None:
    """One subplot per column of ``panels`` that some run has, every run a line, the runs' legend
    below the panels (off the curves); None if no panel."""
    panels = [(c, t) for c, t in panels if any(c in r["metrics"] for r in runs)]
    if not panels:
        return None
    col_x, scale, xlabel = X_AXES[x_axis]
    ncol = 2 if len(panels) <= 4 else 3
    nrow = math.ceil(len(panels) / ncol)
    fig = Figure(figsize=(5.2 * ncol, 3.6 * nrow + 0.3 * len(runs)), layout="constrained")
    axes = fig.subplots(nrow, ncol, squeeze=False)
    for ax, (col, ttl) in zip(axes.flat, panels, strict=False):
        for k, r in enumerate(runs):
            if col in r["metrics"]:
                m = r["metrics"]
                (line,) = ax.plot(m[col_x] * scale, trailing_mean(m[col], smooth), label=r["label"], lw=1.2,
                                  color=f"C{k % 10}")  # fmt: skip
                starts = np.flatnonzero(np.diff(m["chunk"]) != 0) + 1  # first row of chunks 2, 3, ...
                for i in starts:
                    ax.axvline(m[col_x][i] * scale, color=line.get_color(), ls=":", lw=0.8, alpha=0.5)
        ax.set_title(ttl)
        ax.set_xlabel(xlabel)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(panels) :]:
        ax.set_visible(False)
    handles = [fig.axes[0].plot([], [], color=f"C{k % 10}", lw=1.2)[0] for k in range(len(runs))]
    fig.legend(handles, [r["label"] for r in runs], loc="outside lower center", fontsize=8,
               ncol=min(len(runs), 3))  # fmt: skip
    fig.suptitle(title + (f" (trailing mean over {smooth} iterations)" if smooth > 1 else ""))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


def load_track(paths: list[str]) -> dict[str, list[dict]]:
    """Track reports grouped by task, each group sorted by training wall time."""
    groups: dict[str, list[dict]] = {}
    for p in paths:
        path = Path(p)
        try:
            rep = json.loads(path.read_text())
            key = rep["task"]
            float(rep["train_wall_s"]), float(rep["success_rate"])
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise PlotError(f"{path}: not a track report (task, train_wall_s, success_rate): {e}") from e
        groups.setdefault(key, []).append(rep)
    return {k: sorted(v, key=lambda r: r["train_wall_s"]) for k, v in groups.items()}


def plot_success(groups: dict[str, list[dict]], path: Path) -> Path:
    """Success rate of the track reports against their checkpoints' training wall time, one pair
    of lines per task (spread starts, phase 0); the legend right of the axes."""
    fig = Figure(figsize=(8.5, 4.0), layout="constrained")
    ax = fig.add_subplot()
    for task, reps in groups.items():
        wall = [r["train_wall_s"] / 60 for r in reps]
        ax.plot(wall, [r["success_rate"] for r in reps], "o-", label=f"{task}: spread starts")
        ax.plot(
            wall, [r.get("success_rate_from_start", np.nan) for r in reps], "x--", label=f"{task}: phase 0"
        )
    ax.set_xlabel("training wall (min)")
    ax.set_ylabel("success rate")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


def time_to_lines(
    runs: list[dict], groups: dict[str, list[dict]], conditions: list[str], smooth: int
) -> list[str]:
    """One line per (condition, run or report group): when the threshold is first crossed. For a
    run, the column's trailing mean over ``smooth`` iterations counts from the first full window
    (iteration ``smooth``) on: the first iterations (no episode ended yet: 0 falls) never count."""
    lines = []
    for text in conditions:
        col, above, thr = parse_condition(text)
        hits = 0
        for r in runs:
            m = r["metrics"]
            if col not in m:
                continue
            hits += 1
            y = trailing_mean(m[col], smooth)
            y[: max(smooth, 1) - 1] = np.nan  # a full window only: the first iterations say nothing
            wall, steps = time_to(m["wall_s"], y, thr, above), time_to(m["env_steps"], y, thr, above)
            when = "never" if wall is None else f"{wall / 60:.2f} min of training, {steps:,.0f} env steps"
            lines.append(f"{text} | {r['label']}: {when}")
        for task, reps in groups.items():
            if not all(col in rep for rep in reps):
                continue
            hits += 1
            y = np.array([np.nan if rep[col] is None else rep[col] for rep in reps], dtype=float)
            wall = time_to(np.array([rep["train_wall_s"] for rep in reps]), y, thr, above)
            when = "never (in the reports given)" if wall is None else f"{wall / 60:.2f} min of training"
            lines.append(f"{text} | {task} (track reports): {when}")
        if hits == 0:
            raise PlotError(f"--time-to {text!r}: no run has column {col!r} (see metrics.csv's header)")
    return lines


@dataclass
class PlotPlan:
    """What :func:`main` plots and writes, every input checked (:func:`plan_plots`)."""

    runs: list[dict]
    hybrid: list[dict]  # the runs that log the HybridMimic terms
    groups: dict[str, list[dict]]
    out: Path
    files: list[str]  # the PNGs it writes into out


def output_names(runs: list[dict], hybrid: list[dict], groups: dict) -> list[str]:
    """The PNG file names the plots of these runs and reports write."""
    names = [f"curves_{x}.png" for x in X_AXES] if runs else []
    names += [f"hybrid_terms_{x}.png" for x in X_AXES] if hybrid else []
    return names + (["success_wall.png"] if groups else [])


def plan_plots(run_dirs: list[str], track: list[str], out: str, smooth: int, time_to_: list[str]) -> PlotPlan:
    """Check every input before a figure is drawn or written (:class:`PlotError`): something to
    plot, every run folder and report readable, ``--smooth`` a count of iterations the longest
    run has, every ``--time-to`` condition well-formed and on a column some run (or the reports)
    has, and ``--out`` a folder that can take the PNGs."""
    if not run_dirs and not track:
        raise PlotError("give run folders and/or --track reports")
    try:
        check_count(smooth, "--smooth")
    except InputError as e:
        raise PlotError(str(e)) from None
    runs = [load_run(d) for d in run_dirs]
    groups = load_track(track)
    longest = max((len(r["metrics"]["chunk"]) for r in runs), default=0)
    if smooth > 1 and not runs:
        raise PlotError(f"--smooth {smooth}: smooths the run folders' curves, and none is given")
    if smooth > longest > 0:
        raise PlotError(f"--smooth {smooth}: the longest run has {longest} iterations to average over")
    for text in time_to_:
        col, _, _ = parse_condition(text)
        in_reports = any(all(col in rep for rep in reps) for reps in groups.values())
        values = [rep.get(col) for reps in groups.values() for rep in reps]
        numbers = all(v is None or (isinstance(v, (int, float)) and not isinstance(v, bool)) for v in values)
        if in_reports and not numbers:
            raise PlotError(f"--time-to {text!r}: the reports' {col!r} is not a number")
        if not any(col in r["metrics"] for r in runs) and not in_reports:
            raise PlotError(f"--time-to {text!r}: no run has column {col!r} (see metrics.csv's header)")
    hybrid = [r for r in runs if any(c in r["metrics"] for c, _ in HYBRID_PANELS[:5])]
    files = output_names(runs, hybrid, groups)
    try:
        folder = check_out_dir(out, "--out", files)
    except InputError as e:
        raise PlotError(str(e)) from None
    return PlotPlan(runs, hybrid, groups, folder, files)


def main(argv: list[str] | None = None) -> int:
    """Parse and check everything (one line on stderr, exit code 2), then draw and write the PNGs."""
    p = EvalParser(prog="python scripts/plot_results.py", error_prog="plot_results",
                   description=__doc__.split("\n")[0])  # fmt: skip
    p.add_argument("run_dirs", nargs="*", help="joined run folders (runs/<run>/)")
    p.add_argument("--out", default="docs/img/results", help="folder of the PNGs")
    p.add_argument("--smooth", type=int, default=1, help="trailing mean over N iterations")
    p.add_argument("--time-to", action="append", default=[], metavar="COL>VALUE")
    p.add_argument("--track", nargs="+", default=[], metavar="REPORT", help="eval.track JSON reports")
    a = p.parse_args(argv)
    try:
        plan = plan_plots(a.run_dirs, a.track, a.out, a.smooth, a.time_to)
    except PlotError as e:
        return fail("plot_results", e)
    runs, out, written = plan.runs, plan.out, []
    if runs:
        for x in X_AXES:
            written.append(plot_panels(runs, MAIN_PANELS, x, a.smooth, out / f"curves_{x}.png", "training"))
            written.append(plot_panels(plan.hybrid, HYBRID_PANELS, x, a.smooth, out / f"hybrid_terms_{x}.png",
                                       "HybridMimic reward terms"))  # fmt: skip
    if plan.groups:
        written.append(plot_success(plan.groups, out / "success_wall.png"))
    for w in written:
        if w is not None:
            print(f"[plot] wrote {w}")
    if runs and not plan.hybrid:
        print("[plot] no run logs the HybridMimic terms (BeyondMimic runs only): no hybrid_terms_*.png")
    for line in time_to_lines(runs, plan.groups, a.time_to, a.smooth):
        print(f"[time-to] {line}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
