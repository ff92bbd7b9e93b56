"""Report formatting of the sim-to-sim evaluation: the paper's Table V layout and the JSON file."""

from __future__ import annotations

import json
import os
from pathlib import Path

# Table V column order: (metric key of TrackingMetrics, column title).
COLUMNS: tuple[tuple[str, str], ...] = (
    ("base_final_pos_error", "Base Final Position Error (m)"),
    ("base_mean_pos_error", "Base Mean Position Error (m)"),
    ("base_mean_ori_error", "Base Mean Orientation Error (rad)"),
    ("base_lin_vel_rms_error", "Base Velocity Error (m/s)"),
    ("base_ang_vel_rms_error", "Base Angular Velocity Error (rad/s)"),
)


def describe_run(run: dict) -> str:
    s = f"run {run['run']}: "
    if "error" in run:
        return s + f"NOT SCORED ({run['error']})"
    parts = [
        f"{w} rollout fell at t = {run[w + '_fell_at_s']:.2f} s"
        for w in ("train", "eval")
        if run[w + "_fell_at_s"] is not None
    ]
    if run["metrics"] is None:
        return s + "NOT SCORED (" + "; ".join(parts) + ", no common frame)"
    m = run["metrics"]
    tail = (
        f" | metrics over the first {run['common_steps']} of {run['steps']} steps" if run["truncated"] else ""
    )
    return s + ", ".join(fmt(m[k]) for k, _ in COLUMNS) + (" | " + "; ".join(parts) if parts else "") + tail


def fmt(x: float) -> str:
    return f"{x:.4f}" if abs(x) >= 1e-3 or x == 0.0 else f"{x:.1e}"


def markdown_table(report: dict) -> str:
    """Table V layout: the paper's five columns, one row per run and the mean ± std row."""
    head_ = "| Run | " + " | ".join(t for _, t in COLUMNS) + " |"
    lines = [head_, "|" + "---|" * (len(COLUMNS) + 1)]
    for r in report["runs"]:
        flag = " (truncated)" if r["truncated"] and r["metrics"] is not None else ""
        if r["metrics"] is None:
            lines.append(f"| {r['run']} (not scored) |" + " – |" * len(COLUMNS))
        else:
            lines.append(
                f"| {r['run']}{flag} | " + " | ".join(fmt(r["metrics"][k]) for k, _ in COLUMNS) + " |"
            )
    s = report["summary"]
    if s is not None:
        label = f"mean ± std ({report['runs_scored']} runs)"
        lines.append(
            f"| {label} | "
            + " | ".join(f"{fmt(s[k]['mean'])} ± {fmt(s[k]['std'])}" for k, _ in COLUMNS)
            + " |"
        )
    notes = [describe_run(r) for r in report["runs"] if r["truncated"]]
    if notes:
        lines += ["", "Truncated / unscored runs (metrics over the common length before the first fall):"]
        lines += [f"- {n}" for n in notes]
    return "\n".join(lines)


def atomic_write_json(path: Path, obj: dict) -> None:
    """Write ``obj`` as JSON to ``path.tmp`` and move it onto ``path``; a failed write or move
    (e.g. ``path`` is a folder) removes the temporary file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    try:
        tmp.write_text(json.dumps(obj, indent=2))
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
