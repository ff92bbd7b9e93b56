"""Evaluation of a motion-set policy per clip (issue 25): one table row per clip of the set.

* ``python -m hybridmimic_rl.eval.track --checkpoint CKPT`` on a checkpoint trained on a set runs
  ``--episodes`` episodes *per clip* in one batched env (each env tracks one clip of the set:
  :func:`spread_starts`), the spread and from-phase-0 sets as for one clip. The report's top-level
  fields are over all episodes of all clips; ``per_clip`` (:func:`track_report`) has one row per
  clip with the same fields, and the command prints them as a table (:func:`print_track_table`).
* ``python -m hybridmimic_rl.eval.sim2sim --checkpoint CKPT`` on a set checkpoint (no ``--motion``)
  runs the whole sim-to-sim evaluation once per clip (:func:`sim2sim_per_clip`: the Play twin and
  ``--runs`` deploy runs on that clip, the same shifts and seeds for every clip) and writes one
  report with a ``per_clip`` table of the five metrics (mean ± std) and the successes;
  ``--motion CLIP`` evaluates one clip of the set (:func:`set_member`: a clip of the training set
  is a training clip).
"""

from __future__ import annotations

import csv
import io
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hybridmimic_rl.eval.report import COLUMNS, fmt

TRACK_FIELDS = ("success_rate", "success_rate_from_start", "body_pos_err_m", "anchor_pos_err_m",
                "anchor_ori_err_rad", "mean_time_to_fall_s")  # fmt: skip


def clips_note(clips) -> str:
    """`` | set of C clips: a, b, ...`` for a log line (empty for one clip)."""
    return f" | set of {len(clips)} clips: {', '.join(clips.names)}" if len(clips) > 1 else ""


def spread_starts(clips, episodes: int, spread: Callable[[float, int], list[float]]):
    """``(clip ids, start phases)`` of the spread set: ``episodes`` starts spread over each clip
    (``spread(duration, n)``), the clips one after the other (one clip: the single-clip set)."""
    ids: list[int] = []
    phases: list[float] = []
    for i, clip in enumerate(clips.clips):
        ids += [i] * episodes
        phases += spread(float(clip.duration), episodes)
    return ids, phases


def _summary(part: dict, sel: list[int], dt: float) -> dict:
    """The rollout summary fields of the episodes ``sel`` of a rollout's ``per_episode``."""
    ep = part["per_episode"]
    fell = [ep["fell"][i] for i in sel]
    n = sum(ep["error_samples"][i] for i in sel)
    err = [sum(ep["error_sums"][i][k] for i in sel) / n if n else None for k in range(3)]
    fall_s = [ep["length_s"][i] for i in sel if ep["fell"][i]]
    return {
        "episodes": len(sel),
        "success_rate": 1.0 - sum(fell) / len(sel),
        "falls": sum(fell),
        "body_pos_err_m": err[0],
        "anchor_pos_err_m": err[1],
        "anchor_ori_err_rad": err[2],
        "mean_time_to_fall_s": sum(fall_s) / len(fall_s) if fall_s else None,
        "mean_episode_s": sum(ep["length_s"][i] for i in sel) / len(sel),
    }


def track_report(clips, ids: list[int], spread: dict, start: dict, dt: float) -> dict[str, Any]:
    """``{"clips": [...], "per_clip": [row, ...]}`` for a set (``{}`` for one clip): per clip the
    spread set's summary, ``success_rate_from_start`` and the clip's duration."""
    if len(clips) == 1:
        return {}
    rows = []
    for c, name in enumerate(clips.names):
        sel = [i for i, k in enumerate(ids) if k == c]
        row = {"clip": name, "duration_s": float(clips.clips[c].duration), **_summary(spread, sel, dt)}
        row["success_rate_from_start"] = _summary(start, sel, dt)["success_rate"]
        rows.append(row)
    return {"clips": list(clips.names), "per_clip": rows}


def track_table(report: dict) -> str:
    """The per-clip rows of a tracking report as a Markdown table."""
    head = ["clip", "episodes", *TRACK_FIELDS]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in report["per_clip"]:
        vals = ["–" if r[k] is None else f"{r[k]:.3f}" for k in TRACK_FIELDS]
        cells = [r["clip"], str(r["episodes"]), *vals]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def print_track_table(report: dict) -> None:
    if report.get("per_clip"):
        print(track_table(report))


# ------------------------------------------------------------------ sim-to-sim per clip
def set_of_checkpoint(ckpt: dict):
    """The :class:`~hybridmimic_rl.motion.motion_set.MotionSet` a checkpoint was trained on when
    that is a set of two or more clips, else None (a clip, or a set that cannot be read)."""
    from hybridmimic_rl.motion.motion_set import MotionSetError, resolve_motion_set

    trained = ckpt["infos"]["env_cfg"].get("command", {}).get("motion")
    if trained is None:
        return None
    try:
        mset = resolve_motion_set(str(trained))
    except MotionSetError:
        return None  # not readable here: load_inputs reports the training clip as unverified
    return None if mset.is_single else mset


def set_member(ckpt: dict, ckpt_path, motion: str | None, allow_other_motion: bool = False):
    """For a checkpoint trained on a set: ``(clip, name)`` of the set's clip ``motion`` (loaded as
    in training: its entry's rate); None when the checkpoint was trained on one clip, or when
    ``motion`` is another clip and ``allow_other_motion``. A
    :class:`~hybridmimic_rl.eval.inputs.Sim2SimError` for no ``motion`` (one clip is evaluated at
    a time) and for another clip without ``allow_other_motion``."""
    from hybridmimic_rl.eval.inputs import Sim2SimError
    from hybridmimic_rl.motion.library import load_motion

    mset = set_of_checkpoint(ckpt)
    if mset is None:
        return None
    if motion is None:
        raise Sim2SimError(
            f"checkpoint {ckpt_path} was trained on the motion set {mset.name!r} ({', '.join(mset.names)}): "
            "evaluate one clip with --motion CLIP, or run without --motion for the per-clip table"
        )
    hit = next((e for e in mset.entries if motion in (e.name, e.motion)), None)
    if hit is None:
        if allow_other_motion:
            return None
        raise Sim2SimError(
            f"clip mismatch: --motion {motion!r} is not a clip of the set {mset.name!r} checkpoint "
            f"{ckpt_path} was trained on ({', '.join(mset.names)}); pass --allow-other-motion to "
            "evaluate on another clip"
        )
    try:
        return load_motion(hit.motion, fps_out=hit.fps), hit.name
    except (OSError, ValueError, KeyError) as e:
        raise Sim2SimError(f"clip {hit.name!r} of the set {mset.name!r} cannot be loaded: {e}") from e


def sim2sim_per_clip(ckpt_path: str | Path, cfg, log=print) -> dict:
    """The sim-to-sim evaluation once per clip of the checkpoint's set (``cfg.motion`` set to each
    clip in turn; the exports are shared); a report with every clip's report and the table."""
    import dataclasses

    from hybridmimic_rl.eval.inputs import Sim2SimError
    from hybridmimic_rl.eval.sim2sim import evaluate
    from hybridmimic_rl.rl.checkpoint import CheckpointError, load_checkpoint

    try:
        mset = set_of_checkpoint(load_checkpoint(ckpt_path))
    except CheckpointError as e:
        raise Sim2SimError(str(e)) from e
    if mset is None:
        raise Sim2SimError(f"checkpoint {ckpt_path} was not trained on a motion set of two or more clips")
    reports = {}
    for name in mset.names:
        log(f"[sim2sim] clip {name} of the set {mset.name!r}")
        reports[name] = evaluate(ckpt_path, dataclasses.replace(cfg, motion=name), log)
    rows = [sim2sim_row(name, r) for name, r in reports.items()]
    return {"format": "hybridmimic-sim2sim-set-1", "checkpoint": str(ckpt_path), "motion_set": mset.name,
            "clips": list(mset.names), "per_clip": rows, "reports": reports,
            "markdown": sim2sim_table(rows)}  # fmt: skip


def sim2sim_row(name: str, report: dict) -> dict:
    s = report["summary"] or {}
    row: dict[str, Any] = {"clip": name, "runs": len(report["runs"]), "scored": report["runs_scored"],
                           "successes": report["successes"]}  # fmt: skip
    for k, _ in COLUMNS:
        row[k] = s.get(k, {}).get("mean")
        row[k + "_std"] = s.get(k, {}).get("std")
    return row


def sim2sim_table(rows: list[dict]) -> str:
    """Table V's five columns (mean ± std over the runs) with one row per clip."""
    head = "| Clip | Success | " + " | ".join(t for _, t in COLUMNS) + " |"
    lines = [head, "|" + "---|" * (len(COLUMNS) + 2)]
    for r in rows:
        cells = ["–" if r[k] is None else f"{fmt(r[k])} ± {fmt(r[k + '_std'])}" for k, _ in COLUMNS]
        lines.append(f"| {r['clip']} | {r['successes']}/{r['runs']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def sim2sim_csv(rows: list[dict]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]))
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


def is_set_checkpoint(ckpt_path: str | Path) -> bool:
    """Whether a checkpoint file was trained on a set of two or more clips (False when it cannot be
    read: the evaluation then reports the checkpoint's own error)."""
    from hybridmimic_rl.rl.checkpoint import CheckpointError, load_checkpoint

    try:
        return set_of_checkpoint(load_checkpoint(ckpt_path)) is not None
    except CheckpointError:
        return False


def sim2sim_main(ckpt_path: str, cfg, out: str | None, markdown: bool) -> int:
    """``eval.sim2sim --checkpoint`` of a set checkpoint: the per-clip report (JSON, default
    ``<checkpoint dir>/sim2sim_per_clip.json``), ``.md`` and ``.csv`` tables beside it."""
    from hybridmimic_rl.eval.report import atomic_write_json

    report = sim2sim_per_clip(ckpt_path, cfg)
    path = Path(out) if out else Path(ckpt_path).parent / "sim2sim_per_clip.json"
    atomic_write_json(path, {k: v for k, v in report.items() if k != "markdown"})
    path.with_suffix(".md").write_text(report["markdown"] + "\n")
    path.with_suffix(".csv").write_text(sim2sim_csv(report["per_clip"]))
    if markdown:
        for name, r in report["reports"].items():
            from hybridmimic_rl.eval.report import markdown_table

            print(f"\nclip {name}:\n" + markdown_table(r))
    print(report["markdown"])
    print(f"[sim2sim] wrote {path}, {path.with_suffix('.md')}, {path.with_suffix('.csv')}")
    return 0
