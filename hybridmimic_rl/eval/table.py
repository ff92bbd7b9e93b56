"""The paper's Table V over several checkpoints: one cell per (task, variant), metrics (a)-(e) as
mean ± std over the runs, the lowest and second-lowest mean of each task marked (Table V: bold /
underlined), and the per-run success (the deploy rollout did not fall).

``python -m hybridmimic_rl.eval.sim2sim --table CKPT [CKPT ...] --out-dir DIR [--runs 16] [--shift ...]``
(the command line :mod:`hybridmimic_rl.eval.sim2sim` calls this module, which imports the
evaluation library :mod:`hybridmimic_rl.eval.sim2sim_eval`, never the command line) writes
``DIR/table.md`` (Markdown: ``**best**``, ``<u>second</u>``; after each task of the paper's
sim-to-sim Table V its own rows of the same variants, in italics, for reference:
:mod:`.paper_table`), ``DIR/table.csv`` (one row per cell, a ``<metric>_mark`` column: ``best`` /
``second`` / empty), ``DIR/runs.csv`` (one row per run), ``DIR/table.json`` (every cell's full
report, the paper's rows of the tasks) and the paper's Figs. 3-5 per task
(:mod:`hybridmimic_rl.eval.figures`). Every cell runs the same shifts with the same seeds, so run
``i`` of every cell meets the same perturbed robot (a paired comparison). A task is the clip the
checkpoint is evaluated on (its file stem or built-in name).
"""

from __future__ import annotations

import csv
import dataclasses
import io
from dataclasses import dataclass
from pathlib import Path

from hybridmimic_rl.eval.inputs import Sim2SimError
from hybridmimic_rl.eval.paper_table import PAPER_SIM2SIM, paper_rows
from hybridmimic_rl.eval.report import COLUMNS, fmt
from hybridmimic_rl.rl.preflight import InputError

VARIANT_LABELS = {
    "beyondmimic": "BeyondMimic",
    "hybrid_fcs": "HybridMimic+FCS",
    "hybrid_fcs_rtc": "HybridMimic+FCS-RTC",
    "hybrid": "HybridMimic",
}
VARIANT_ORDER = tuple(VARIANT_LABELS)  # Table V's row order within a task
METRICS = tuple(k for k, _ in COLUMNS)
TABLE_FORMAT = "hybridmimic-sim2sim-table-1"
TABLE_FILES = ("table.md", "table.csv", "runs.csv", "table.json")
# not a Table V column: each rollout's travel along the reference (eval/travel.py), mean over the
# runs in which neither rollout fell
TRAVEL_TITLE = "Travel along the reference (q_train / q_eval)"


@dataclass
class Cell:
    """One Table V cell: a checkpoint's runs on one task."""

    task: str
    variant: str
    checkpoint: str
    stats: dict[str, tuple[float, float]] | None  # metric -> (mean, std); None: no run scored
    runs: list[dict]  # the report's runs

    @property
    def label(self) -> str:
        return VARIANT_LABELS.get(self.variant, self.variant)

    @property
    def successes(self) -> int:
        return sum(bool(r.get("success")) for r in self.runs)

    def travel(self, which: str) -> float | None:
        """Mean travel ratio of the ``which`` ("train" / "eval") rollouts over the runs in which
        neither rollout fell (:func:`hybridmimic_rl.eval.travel.travel_ratio_np`). Both ratios of a
        run are taken over its scored frames, up to the first fall of either rollout, over which
        the reference may move little, so a run with a fall can have any ratio (-3.7 and +6.2 in
        the jump table of session 14) that says nothing of how far the motion went. None: no such
        run (all fell, a reference that stays in place, or a report written before the field)."""
        whole = [r for r in self.runs if r.get("eval_fell_at_s") is None and r.get("train_fell_at_s") is None]
        vals = [r["travel"][which] for r in whole if (r.get("travel") or {}).get(which) is not None]
        return sum(vals) / len(vals) if vals else None

    def travel_text(self) -> str:
        t = [self.travel(w) for w in ("train", "eval")]
        return "–" if t == [None, None] else " / ".join("–" if x is None else f"{x:.2f}" for x in t)


def task_name(motion: str) -> str:
    """The task a clip stands for: its file stem (``data/walk.npz`` → ``walk``) or built-in name."""
    return Path(str(motion)).stem


def cell_from_report(report: dict) -> Cell:
    s = report["summary"]
    stats = None if s is None else {k: (float(s[k]["mean"]), float(s[k]["std"])) for k in METRICS}
    return Cell(task_name(report["motion"]), report["variant"], report["checkpoint"], stats, report["runs"])


def sorted_cells(cells: list[Cell]) -> list[Cell]:
    """Tasks in order of first appearance, Table V's variant order within each."""
    tasks = list(dict.fromkeys(c.task for c in cells))
    rank = {v: i for i, v in enumerate(VARIANT_ORDER)}
    return sorted(cells, key=lambda c: (tasks.index(c.task), rank.get(c.variant, len(rank)), c.variant))


def marks(cells: list[Cell]) -> dict[tuple[int, str], str]:
    """``{(cell index, metric): "best" | "second"}``: per task and metric the lowest mean (ties all
    best) and the next lowest distinct mean; cells without scored runs take no part."""
    out: dict[tuple[int, str], str] = {}
    for task in dict.fromkeys(c.task for c in cells):
        idx = [i for i, c in enumerate(cells) if c.task == task and c.stats is not None]
        for m in METRICS:
            values = sorted({cells[i].stats[m][0] for i in idx})  # type: ignore[index]
            for i in idx:
                v = cells[i].stats[m][0]  # type: ignore[index]
                if v == values[0]:
                    out[(i, m)] = "best"
                elif len(values) > 1 and v == values[1]:
                    out[(i, m)] = "second"
    return out


def caption(cfg) -> str:
    names = ", ".join(cfg.shifts.names) or "none (nominal robot)"
    return (
        f"Sim-to-sim tracking errors (Table V layout): training env (q_train) vs the MuJoCo C deploy loop "
        f"(q_eval), shifts: {names}; {cfg.runs} runs per cell (seeds {cfg.shifts.seed}.."
        f"{cfg.shifts.seed + cfg.runs - 1}), mean ± std over the scored runs; **bold**: lowest, "
        "<u>underlined</u>: second lowest of the task; Success: runs whose deploy rollout did not fall; "
        "Travel (not a Table V column): each rollout's horizontal displacement along the reference's "
        "as a fraction of it (1: as far as the reference, 0: in place), mean over the runs in which "
        "neither rollout fell."
    )


def table_markdown(cells: list[Cell], title: str = "", paper: bool = True) -> str:
    """Table V in Markdown. With ``paper``, each task's cells are followed by the paper's own
    sim-to-sim rows of the same variants (:mod:`.paper_table`), labelled ``paper: <model>``, in
    italics, unmarked, success "–" (the paper reports none)."""
    mk = marks(cells)
    head = "| Task | Model | " + " | ".join(t for _, t in COLUMNS) + f" | Success | {TRAVEL_TITLE} |"
    lines = ([title, ""] if title else []) + [head, "|" + "---|" * (len(COLUMNS) + 4)]
    prev = None
    for i, c in enumerate(cells):
        row = [c.task if c.task != prev else "", c.label]
        prev = c.task
        for m in METRICS:
            if c.stats is None:
                row.append("–")
                continue
            s = f"{fmt(c.stats[m][0])} ± {fmt(c.stats[m][1])}"
            row.append({"best": f"**{s}**", "second": f"<u>{s}</u>"}.get(mk.get((i, m), ""), s))
        row += [f"{c.successes}/{len(c.runs)}", c.travel_text()]
        lines.append("| " + " | ".join(row) + " |")
        last_of_task = i + 1 == len(cells) or cells[i + 1].task != c.task
        if paper and last_of_task:
            variants = [x.variant for x in cells if x.task == c.task]
            for v, values in paper_rows(c.task, variants):
                label = VARIANT_LABELS.get(v, v)
                cols = ["", f"*paper: {label}*", *(f"*{m} ± {sd}*" for m, sd in values), "–", "–"]
                lines.append("| " + " | ".join(cols) + " |")
    return "\n".join(lines)


def paper_caption(cells: list[Cell]) -> str:
    """The caption's sentence on the paper rows, or "" where no task has any."""
    tasks = dict.fromkeys(c.task for c in cells)
    if not any(paper_rows(t, [c.variant for c in cells if c.task == t]) for t in tasks):
        return ""
    return (" *paper:* rows in italics are the paper's own Table V (Isaac Lab → MuJoCo, 256 trained "
            "trajectories; hybridmimic_rl/eval/paper_table.py), beside ours for reference, "
            "not marked.")


def table_csv(cells: list[Cell]) -> str:
    mk = marks(cells)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["task", "variant", "model", "checkpoint", "runs", "runs_scored", "successes", "success_rate"]
               + [f"{m}_{x}" for m in METRICS for x in ("mean", "std", "mark")]
               + ["travel_train_mean", "travel_eval_mean"])  # fmt: skip
    for i, c in enumerate(cells):
        scored = sum(r["metrics"] is not None for r in c.runs)
        row = [c.task, c.variant, c.label, c.checkpoint, len(c.runs), scored, c.successes,
               f"{c.successes / len(c.runs):.4f}"]  # fmt: skip
        for m in METRICS:
            if c.stats is None:
                row += ["", "", ""]
            else:
                row += [repr(c.stats[m][0]), repr(c.stats[m][1]), mk.get((i, m), "")]
        row += ["" if c.travel(x) is None else repr(c.travel(x)) for x in ("train", "eval")]
        w.writerow(row)
    return buf.getvalue()


def runs_csv(cells: list[Cell]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["task", "variant", "checkpoint", "run", "success", "eval_fell_at_s", "train_fell_at_s",
                "truncated", "common_steps", "steps", "error", *METRICS,
                "travel_train", "travel_eval"])  # fmt: skip
    for c in cells:
        for r in c.runs:
            met, tr = r["metrics"] or {}, r.get("travel") or {}
            fell = (r.get("eval_fell_at_s"), r.get("train_fell_at_s"))
            w.writerow([c.task, c.variant, c.checkpoint, r["run"], bool(r["success"]), *fell, r["truncated"],
                        r["common_steps"], r["steps"], r.get("error", ""),
                        *(repr(met[m]) if m in met else "" for m in METRICS),
                        *("" if tr.get(x) is None else repr(tr[x]) for x in ("train", "eval"))])  # fmt: skip
    return buf.getvalue()


def plan_cells(ckpts: list[str], cfg, out_dir: Path) -> list:
    """Check every cell before anything runs (:func:`~hybridmimic_rl.eval.sim2sim_eval.plan_evaluation`
    with the cell's export folder under ``out_dir``), then that no two checkpoints are the same
    ``(task, variant)`` and that ``out_dir`` can take the table files and figures; the plans, in
    the order given. Nothing is written."""
    from hybridmimic_rl.eval.figures import figure_names
    from hybridmimic_rl.eval.preflight import check_out_dir
    from hybridmimic_rl.eval.sim2sim_eval import EXPORT_FILES, plan_evaluation

    try:
        check_out_dir(out_dir, "--out-dir", TABLE_FILES)
    except InputError as e:
        raise Sim2SimError(str(e)) from None
    plans, seen = [], {}
    for i, ck in enumerate(ckpts):
        plan = plan_evaluation(ck, dataclasses.replace(cfg, export_dir=str(out_dir / "exported")))
        plan.export_dir = out_dir / "exported" / f"{i:02d}_{plan.variant}"
        key = (task_name(plan.motion), plan.variant)
        if key in seen:
            raise Sim2SimError(
                f"checkpoints {seen[key]} and {ck} are both task {key[0]!r} x variant {key[1]!r}"
            )
        seen[key] = ck
        plans.append(plan)
    try:
        for task in dict.fromkeys(task_name(p.motion) for p in plans):
            check_out_dir(out_dir, "--out-dir", figure_names(task))
        for p in plans:
            check_out_dir(p.export_dir, "--out-dir", EXPORT_FILES)
    except InputError as e:
        raise Sim2SimError(str(e)) from None
    return plans


def run_table(ckpts: list[str], cfg, out_dir: Path, log=print) -> dict:
    """Evaluate every checkpoint under ``cfg`` and write the table files and figures to ``out_dir``
    (every cell is checked first: :func:`plan_cells`)."""
    cfg.validate()
    return run_planned_table(plan_cells(ckpts, cfg, out_dir), cfg, out_dir, log)


def run_planned_table(plans: list, cfg, out_dir: Path, log=print) -> dict:
    """Run the checked cells of :func:`plan_cells`; write ``table.md``, ``table.csv``,
    ``runs.csv``, ``table.json`` and Figs. 3-5 per task to ``out_dir``."""
    from hybridmimic_rl.eval.figures import task_figures
    from hybridmimic_rl.eval.report import atomic_write_json
    from hybridmimic_rl.eval.sim2sim_eval import run_evaluation

    if cfg.runs < 16:
        log(f"[table] note: {cfg.runs} runs per cell (the paper's protocol here is >= 16)")
    out_dir.mkdir(parents=True, exist_ok=True)
    cells, traces, reports = [], {}, []
    for i, plan in enumerate(plans):
        label = VARIANT_LABELS.get(plan.variant, plan.variant)
        log(f"[table] cell {i + 1}/{len(plans)}: task {task_name(plan.motion)} x {label} ({plan.ckpt_path})")
        c = dataclasses.replace(cfg, export_dir=str(plan.export_dir), record_first_run=True)
        report, tr = run_evaluation(plan, c, log)
        cell = cell_from_report(report)
        cells.append(cell)
        traces[(cell.task, cell.variant)] = tr
        reports.append(report)
    cells = sorted_cells(cells)
    md = table_markdown(cells, caption(cfg) + paper_caption(cells))
    files = [out_dir / n for n in TABLE_FILES]
    files[0].write_text(md + "\n")
    files[1].write_text(table_csv(cells))
    files[2].write_text(runs_csv(cells))
    paper = {t: PAPER_SIM2SIM[t] for t in dict.fromkeys(c.task for c in cells) if t in PAPER_SIM2SIM}
    atomic_write_json(files[3], {"format": TABLE_FORMAT, "caption": caption(cfg), "cells": reports,
                                 "paper_sim2sim": paper})  # fmt: skip
    for task in dict.fromkeys(c.task for c in cells):
        entries = [(c.label, c.variant, traces[(c.task, c.variant)]) for c in cells if c.task == task]
        files += task_figures(task, entries, out_dir)
        log(f"[table] figures of task {task} written")
    return {"markdown": md, "files": files, "cells": cells}
