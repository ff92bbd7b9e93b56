"""Evaluation of a motion-set policy per clip (issue 25): one table row per clip of the set.

* ``python -m hybridmimic_rl.eval.track --checkpoint CKPT`` on a checkpoint trained on a set runs
  ``--episodes`` episodes *per clip* in one batched env (each env tracks one clip of the set:
  :func:`spread_starts`, drawn by :class:`SpreadStarts`), the spread and from-phase-0 sets as for
  one clip. ``plan_track`` loads and checks every clip of the set before the env is built. The
  report's top-level fields are over all episodes of all clips; ``per_clip``
  (:func:`track_report`) has one row per clip with the same fields, and the command prints them as
  a table (:func:`print_track_table`).
* ``python -m hybridmimic_rl.eval.sim2sim --checkpoint CKPT`` on a set checkpoint (no ``--motion``)
  runs the whole sim-to-sim evaluation once per clip: :func:`plan_per_clip` checks every clip's
  evaluation (:func:`~hybridmimic_rl.eval.sim2sim_eval.plan_evaluation`) before any rollout,
  :func:`run_per_clip` runs them (:func:`~hybridmimic_rl.eval.sim2sim_eval.run_evaluation`: the
  Play twin and ``--runs`` deploy runs on that clip, the same shifts and seeds for every clip) and
  returns one report with a ``per_clip`` table of the five metrics (mean ± std) and the successes
  (:func:`write_per_clip`: JSON, ``.md``, ``.csv``); ``--motion CLIP`` evaluates one clip of the
  set (:func:`hybridmimic_rl.eval.inputs.set_member`: a clip of the training set is a training
  clip). ``--table`` with a set checkpoint and no ``--motion`` is refused in one line asking for
  ``--motion CLIP`` (a Table V cell is one clip).
"""

from __future__ import annotations

import csv
import dataclasses
import io
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from hybridmimic_rl.eval.inputs import ClipError, Sim2SimError, set_of_checkpoint
from hybridmimic_rl.eval.report import COLUMNS, fmt

TRACK_FIELDS = ("success_rate", "success_rate_from_start", "body_pos_err_m", "anchor_pos_err_m",
                "anchor_ori_err_rad", "mean_time_to_fall_s")  # fmt: skip


class SpreadStarts:
    """Stands in for MimicEnv's :class:`~hybridmimic_rl.envs.commands.AdaptiveSampler`: every reset
    draws ``phases`` (one start phase per env, s) on ``clips`` (one clip of the set per env; None:
    clip 0); no adaptation."""

    def __init__(self, phases: torch.Tensor, clips: torch.Tensor | None = None) -> None:
        self.phases, self.clips = phases, clips

    def draw(self, k: int) -> tuple[torch.Tensor, torch.Tensor]:
        if k != self.phases.shape[0]:
            raise ValueError(f"SpreadStarts holds {self.phases.shape[0]} phases, {k} requested")
        clips = torch.zeros_like(self.phases, dtype=torch.long) if self.clips is None else self.clips
        return clips.clone(), self.phases.clone()

    def update(self, *_args: Any) -> None:
        """Failure statistics are not collected: the start phases are fixed."""

    def entropy(self) -> torch.Tensor:
        return torch.ones((), device=self.phases.device)

    def clip_probabilities(self) -> torch.Tensor:
        """Share of the envs on each clip (the per-clip statistics of a set read it)."""
        n = int(self.clips.max()) + 1 if self.clips is not None else 1
        clips = self.clips if self.clips is not None else torch.zeros_like(self.phases, dtype=torch.long)
        return torch.bincount(clips, minlength=n).float() / clips.numel()

    def clip_failures(self) -> torch.Tensor:
        return torch.zeros_like(self.clip_probabilities())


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
@dataclass
class SetPlan:
    """A checked per-clip sim-to-sim evaluation of a set checkpoint (:func:`plan_per_clip`): one
    checked :class:`~hybridmimic_rl.eval.sim2sim_eval.Plan` per clip; nothing run or written yet."""

    ckpt_path: Path
    motion_set: str
    plans: dict[str, Any]  # clip name -> sim2sim_eval.Plan (cfg.motion = that clip)


def plan_per_clip(ckpt_path: str | Path, cfg) -> SetPlan:
    """:func:`~hybridmimic_rl.eval.sim2sim_eval.plan_evaluation` of every clip of the checkpoint's
    set (``cfg.motion`` set to each clip in turn), all before any rollout; a
    :class:`~hybridmimic_rl.eval.inputs.Sim2SimError` for a checkpoint that was not trained on a
    set of two or more clips, or the first problem: a clip's own
    (:class:`~hybridmimic_rl.eval.inputs.ClipError`) names the clip and the set, any other (an
    option, the device, the export folder) is the same for every clip and keeps its own message."""
    from hybridmimic_rl.eval.preflight import check_policy_checkpoint
    from hybridmimic_rl.eval.sim2sim_eval import plan_evaluation
    from hybridmimic_rl.rl.preflight import InputError

    try:
        ckpt, _ = check_policy_checkpoint(ckpt_path)
    except InputError as e:
        raise Sim2SimError(str(e)) from None
    mset = set_of_checkpoint(ckpt)
    if mset is None:
        raise Sim2SimError(f"checkpoint {ckpt_path} was not trained on a motion set of two or more clips")
    plans = {}
    for name in mset.names:
        try:
            plans[name] = plan_evaluation(ckpt_path, dataclasses.replace(cfg, motion=name))
        except ClipError as e:
            where = f"clip {name!r} of the set {mset.name!r}"
            raise ClipError(str(e) if str(e).startswith(where) else f"{where}: {e}") from None
    return SetPlan(Path(ckpt_path), mset.name, plans)


def run_per_clip(plan: SetPlan, cfg, log=print) -> dict:
    """:func:`~hybridmimic_rl.eval.sim2sim_eval.run_evaluation` of each clip's plan (the exports
    are shared); a report with every clip's report and the table."""
    from hybridmimic_rl.eval.sim2sim_eval import run_evaluation

    reports = {}
    for name, p in plan.plans.items():
        log(f"[sim2sim] clip {name} of the set {plan.motion_set!r}")
        reports[name] = run_evaluation(p, dataclasses.replace(cfg, motion=name), log)[0]
    rows = [sim2sim_row(name, r) for name, r in reports.items()]
    return {"format": "hybridmimic-sim2sim-set-1", "checkpoint": str(plan.ckpt_path),
            "motion_set": plan.motion_set, "clips": list(plan.plans), "per_clip": rows, "reports": reports,
            "markdown": sim2sim_table(rows)}  # fmt: skip


def sim2sim_per_clip(ckpt_path: str | Path, cfg, log=print) -> dict:
    """:func:`plan_per_clip` then :func:`run_per_clip`: the sim-to-sim evaluation once per clip of
    the checkpoint's set."""
    return run_per_clip(plan_per_clip(ckpt_path, cfg), cfg, log)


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


def per_clip_files(out: Path) -> tuple[Path, Path, Path]:
    """The JSON report and the ``.md`` and ``.csv`` tables beside it."""
    return out, out.with_suffix(".md"), out.with_suffix(".csv")


def write_per_clip(out: Path, report: dict) -> tuple[Path, Path, Path]:
    """Write a :func:`run_per_clip` report: the JSON (without the Markdown) and the two tables."""
    from hybridmimic_rl.eval.report import atomic_write_json

    js, md, csv_path = per_clip_files(Path(out))
    atomic_write_json(js, {k: v for k, v in report.items() if k != "markdown"})
    md.write_text(report["markdown"] + "\n")
    csv_path.write_text(sim2sim_csv(report["per_clip"]))
    return js, md, csv_path
