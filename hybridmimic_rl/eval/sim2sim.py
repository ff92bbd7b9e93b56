"""``python -m hybridmimic_rl.eval.sim2sim``: the sim-to-sim evaluation's command line (Sec. V, Table V).

``python -m hybridmimic_rl.eval.sim2sim --checkpoint PATH [--runs 5] [--shift NAME ...]``
``python -m hybridmimic_rl.eval.sim2sim --table CKPT [CKPT ...] --out-dir DIR [--runs 16] [--shift ...]``

The evaluation itself is the library :mod:`hybridmimic_rl.eval.sim2sim_eval` (q_train in the
Play twin, q_eval in the MuJoCo C deploy loop under the shifts, metrics (a)-(e)); Table V and
Figs. 3-5 are :mod:`hybridmimic_rl.eval.table` and :mod:`hybridmimic_rl.eval.figures`. A checkpoint
trained on a motion set is evaluated once per clip without ``--motion``, one table row each
(:mod:`hybridmimic_rl.eval.per_clip`: ``sim2sim_per_clip.json`` / ``.md`` / ``.csv``); ``--motion
CLIP`` evaluates one clip of the set. This module only parses and checks the options and calls
them; no library module imports it.

Every bad input is refused before any rollout runs and before anything is written: one line
``sim2sim: error: ...`` on stderr, exit code 2 (docs/EVAL.md lists the cases).
"""

from __future__ import annotations

import sys
from pathlib import Path

from hybridmimic_rl.eval.deploy import MODELS
from hybridmimic_rl.eval.inputs import Sim2SimError, check_clip, clip_steps, load_inputs
from hybridmimic_rl.eval.per_clip import (
    is_set_checkpoint,
    per_clip_files,
    plan_per_clip,
    run_per_clip,
    write_per_clip,
)
from hybridmimic_rl.eval.preflight import EvalParser, check_out_file
from hybridmimic_rl.eval.report import COLUMNS, atomic_write_json, markdown_table
from hybridmimic_rl.eval.shifts import ShiftCfg
from hybridmimic_rl.eval.sim2sim_eval import (
    REPORT_FORMAT,
    Plan,
    Sim2SimCfg,
    evaluate,
    fall_index,
    plan_evaluation,
    run_evaluation,
    score_run,
    train_rollout,
)
from hybridmimic_rl.rl.preflight import InputError, fail

# the library's names that the command line's users (and tests) reach through this module
__all__ = [
    "COLUMNS", "REPORT_FORMAT", "Sim2SimCfg", "Sim2SimError", "check_clip", "clip_steps", "evaluate",
    "fall_index", "load_inputs", "main", "markdown_table", "parser", "score_run", "train_rollout",
]  # fmt: skip
PROG = "sim2sim"


def parser() -> EvalParser:
    from hybridmimic_rl.eval.shifts import SHIFT_NAMES

    p = EvalParser(prog="python -m hybridmimic_rl.eval.sim2sim", error_prog=PROG,
                   description=__doc__.split("\n")[0])  # fmt: skip
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--checkpoint", help="evaluate one checkpoint")
    src.add_argument("--table", nargs="+", metavar="CKPT", help="Table V over checkpoints (task x variant)")
    p.add_argument("--out-dir", default=None, help="--table: where table.md/.csv, runs.csv, figures go")
    p.add_argument("--runs", type=int, default=None, help="runs per checkpoint (default 5; --table: 16)")
    p.add_argument("--shift", nargs="+", default=None, metavar="NAME",
                   help=f"domain shifts: {', '.join(SHIFT_NAMES)}, all, none (default: base)")  # fmt: skip
    p.add_argument("--model", default=None, choices=list(MODELS), help="controller model (default mujoco)")
    p.add_argument("--controller-hz", type=float, default=None, help="deploy controller rate (default 500)")
    p.add_argument("--out", default=None, help="JSON report (default: <checkpoint dir>/sim2sim.json)")
    p.add_argument("--markdown", action="store_true", help="print the Table V style Markdown table")
    p.add_argument("--motion", default=None, help="clip file / built-in name (default: the checkpoint's)")
    p.add_argument("--allow-other-motion", action="store_true", help="--motion may differ from training's")
    p.add_argument("--steps", type=int, default=None, help="policy steps (default: the whole clip)")
    p.add_argument("--backend", default=None, choices=["mjc", "warp"], help="training-env backend")
    p.add_argument("--device", default=None, help="training-env device (default: cuda if available)")
    p.add_argument("--export-dir", default=None, help="ONNX + metadata folder (default: <ckpt dir>/exported)")
    p.add_argument("--friction", type=float, nargs=2, default=None, metavar=("LO", "HI"),
                   help="base shift: foot friction range (default 0.8 1.2)")  # fmt: skip
    p.add_argument("--mass-scale", type=float, default=None, help="base shift: masses x U(1-a, 1+a) (0.03)")
    p.add_argument("--seed", type=int, default=0, help="run i draws its shifts from seed + i (>= 0)")
    p.add_argument("--no-perturb", action="store_true", help="same as --shift none")
    p.add_argument(
        "--import", dest="imports", action="append", default=[], metavar="MODULE",
        help="import a module that registers its own tasks first (dotted name or .py path; repeatable)",
    )  # fmt: skip
    return p


def cfg_from_args(a) -> Sim2SimCfg:
    """The evaluation config of the parsed options, with their contradictions refused."""
    from hybridmimic_rl.eval.shifts import parse_shifts

    if a.no_perturb and a.shift:
        raise Sim2SimError(f"--no-perturb means --shift none; it contradicts --shift {' '.join(a.shift)}")
    names = parse_shifts(["none"] if a.no_perturb else a.shift or ["base"])
    for option, value in (("--friction", a.friction), ("--mass-scale", a.mass_scale)):
        if value is not None and "base" not in names:
            raise Sim2SimError(
                f"{option} sets a range of the base shift, which this evaluation does not run "
                f"(shifts: {', '.join(names) or 'none'})"
            )
    base = ShiftCfg()
    shifts = ShiftCfg(
        names=names, seed=a.seed, friction=tuple(a.friction) if a.friction is not None else base.friction,
        mass_scale=a.mass_scale if a.mass_scale is not None else base.mass_scale,
    )  # fmt: skip
    runs = a.runs if a.runs is not None else (16 if a.table else 5)
    cfg = Sim2SimCfg(
        runs=runs, controller_hz=a.controller_hz, model=a.model,
        backend=a.backend, device=a.device, motion=a.motion, allow_other_motion=a.allow_other_motion,
        steps=a.steps, export_dir=a.export_dir, shifts=shifts,
    )  # fmt: skip
    cfg.validate()
    return cfg


def check_controller_options(a, plans: list[Plan]) -> None:
    """``--controller-hz`` / ``--model`` set the centroidal controller: refused when no checkpoint
    has one (BeyondMimic only), as the loop could not do what they say."""
    given = [o for o, v in (("--controller-hz", a.controller_hz), ("--model", a.model)) if v is not None]
    if given and all(p.meta["controller"] is None for p in plans):
        which = ", ".join(str(p.ckpt_path) for p in plans)
        raise Sim2SimError(
            f"{' and '.join(given)} set the centroidal controller, but {which} "
            f"{'is a BeyondMimic checkpoint' if len(plans) == 1 else 'are BeyondMimic checkpoints'} "
            "without one"
        )


def main(argv: list[str] | None = None) -> int:
    """Parse, check every input, then evaluate one checkpoint or write Table V."""
    a = parser().parse_args(argv)
    try:  # a bad $HYBRIDMIMIC_CLIPS folder or --import module: one line
        import tasks

        tasks.import_modules(a.imports)
    except ValueError as e:
        return fail(PROG, e)
    try:
        cfg = cfg_from_args(a)
        if a.table:
            return _table(a, cfg)
        if a.out_dir is not None:
            raise Sim2SimError("--out-dir is for --table; one checkpoint's report goes to --out FILE")
        if a.motion is None and is_set_checkpoint(a.checkpoint):  # one report row per clip of the set
            return _per_clip(a, cfg)
        out = check_out_file(a.out or Path(a.checkpoint).parent / "sim2sim.json", "--out")
        plan = plan_evaluation(a.checkpoint, cfg)
        check_controller_options(a, [plan])
    except InputError as e:  # Sim2SimError is one
        return fail(PROG, e)
    report, _ = run_evaluation(plan, cfg)
    atomic_write_json(out, report)
    if a.markdown:
        print(markdown_table(report))
    print(f"[sim2sim] wrote {out}")
    return 0


def _per_clip(a, cfg: Sim2SimCfg) -> int:
    """A set checkpoint without ``--motion``: every clip's evaluation checked, then run; the report
    and its tables (default ``<checkpoint dir>/sim2sim_per_clip.json``, ``.md`` and ``.csv``)."""
    out = Path(a.out) if a.out else Path(a.checkpoint).parent / "sim2sim_per_clip.json"
    for path in per_clip_files(out):
        check_out_file(path, "--out")
    plan = plan_per_clip(a.checkpoint, cfg)
    check_controller_options(a, list(plan.plans.values()))
    report = run_per_clip(plan, cfg)
    files = write_per_clip(out, report)
    if a.markdown:
        for name, r in report["reports"].items():
            print(f"\nclip {name}:\n" + markdown_table(r))
    print(report["markdown"])
    print(f"[sim2sim] wrote {', '.join(str(p) for p in files)}")
    return 0


def _table(a, cfg: Sim2SimCfg) -> int:
    from hybridmimic_rl.eval.table import plan_cells, run_planned_table

    if a.out_dir is None:
        raise Sim2SimError("--table needs --out-dir DIR (table.md, table.csv, runs.csv, fig*.png)")
    if a.export_dir or a.out:
        raise Sim2SimError("--table writes its exports and JSON under --out-dir; drop --export-dir/--out")
    plans = plan_cells(a.table, cfg, Path(a.out_dir))
    check_controller_options(a, plans)
    out = run_planned_table(plans, cfg, Path(a.out_dir))
    print(out["markdown"])
    print(f"[sim2sim] wrote {', '.join(str(p) for p in out['files'])}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
