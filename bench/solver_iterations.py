"""Does raising the constraint solver's iteration caps change speed or tracking? (issue 27, item 2)

For each ``iterations,ls_iterations`` setting (the T1 MJCF's own is 10,20):

1. ``physics``: the physics ceiling of ``bench/throughput.py`` (worlds at random phases of the clip,
   PD tracking the reference, ``step(10)`` per policy step, one CUDA graph on warp + cuda) with the
   setting in ``backend_cfg``; median ms per policy step, and the share of world-substeps whose
   solver stopped at the iteration / line-search cap (``sim.solver_caps``).
2. ``track`` (with ``--checkpoint``): ``hybridmimic_rl.eval.track.evaluate`` of the checkpoint on
   the same backend with the setting (``--env backend_cfg={...}``): success rate and body / anchor
   errors over ``--episodes`` spread start phases and as many from phase 0.

    python bench/solver_iterations.py --device cuda --num-envs 8192 --settings 10,20 30,60 \\
        --checkpoint models/T1-Walk-Hybrid.pt --episodes 1024 --out $OUT/solver_iterations.json
    python bench/solver_iterations.py --device cpu --backend mjc --num-envs 4 --steps 3 --settings 1,1 10,20
"""

from __future__ import annotations

import argparse
import datetime
import json
import platform
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import tasks  # noqa: E402
from bench.throughput import bench_physics  # noqa: E402


def parse_setting(text: str) -> tuple[int, int]:
    try:
        it, ls = (int(x) for x in text.split(","))
    except ValueError as e:
        raise argparse.ArgumentTypeError(
            f"a setting is ITERATIONS,LS_ITERATIONS (e.g. 10,20), got {text!r}"
        ) from e
    if it < 1 or ls < 1:
        raise argparse.ArgumentTypeError(f"iterations and ls_iterations must be >= 1, got {text!r}")
    return it, ls


def physics_row(a, it: int, ls: int) -> dict:
    """``bench/throughput.py``'s physics-ceiling row with the solver caps of this setting."""
    env_cfg, _ = tasks.get_cfgs(f"T1-{a.motion_task}-BeyondMimic")
    args = SimpleNamespace(backend=a.backend, device=a.device, motion=env_cfg.command.motion, seed=0,
                           steps=a.steps, warmup=a.warmup)  # fmt: skip
    return bench_physics(args, a.num_envs, env_cfg, iterations=it, ls_iterations=ls)


def track_row(a, it: int, ls: int) -> dict:
    from hybridmimic_rl.eval.track import evaluate

    t0 = time.perf_counter()
    cfg = json.dumps({"iterations": it, "ls_iterations": ls})
    rep = evaluate(
        a.checkpoint,
        a.episodes,
        a.device,
        a.backend,
        env_overrides=[f"backend_cfg={cfg}"],
        log=lambda *_: None,
    )
    keys = (
        "success_rate",
        "success_rate_from_start",
        "body_pos_err_m",
        "anchor_pos_err_m",
        "anchor_ori_err_rad",
    )
    return {k: rep[k] for k in keys} | {"wall_s": time.perf_counter() - t0, "task": rep["task"]}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    p.add_argument("--backend", default="warp", choices=["warp", "mjc"])
    p.add_argument("--num-envs", type=int, default=8192)
    p.add_argument("--motion-task", default="Walk", help="the clip of task T1-<this>-BeyondMimic")
    p.add_argument("--settings", type=parse_setting, nargs="+", default=[(10, 20), (30, 60)])
    p.add_argument("--steps", type=int, default=30, help="timed policy steps of the physics rows")
    p.add_argument("--warmup", type=int, default=5)
    p.add_argument("--checkpoint", default=None, help="also evaluate this checkpoint's tracking per setting")
    p.add_argument("--episodes", type=int, default=512)
    p.add_argument("--out", default=None)
    a = p.parse_args(argv)
    if a.checkpoint is not None and not Path(a.checkpoint).is_file():
        p.error(f"--checkpoint {a.checkpoint}: no such file")
    if a.steps < 1 or a.num_envs < 1 or a.episodes < 1 or a.warmup < 0:
        p.error("--steps, --num-envs, --episodes must be >= 1 and --warmup >= 0")
    rows = []
    for it, ls in a.settings:
        row = {"iterations": it, "ls_iterations": ls, "physics": physics_row(a, it, ls)}
        if a.checkpoint:
            row["track"] = track_row(a, it, ls)
        rows.append(row)
        ph = row["physics"]
        line = f"[solver] it {it:3d} ls {ls:3d} | {ph['ms_per_policy_step']:8.2f} ms/step | caps " + " ".join(
            f"{k[10:]} {100 * v:.3f} %" for k, v in ph.items() if k.startswith("cap_share_")
        )
        if "track" in row:
            t = row["track"]
            line += (
                f" | success {t['success_rate']:.3f} anchor {t['anchor_pos_err_m']:.4f} m "
                f"body {t['body_pos_err_m']:.4f} m"
            )
        print(line, flush=True)
    meta = {
        "bench": "solver_iterations",
        "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "device": a.device,
        "card": torch.cuda.get_device_name()
        if a.device.startswith("cuda")
        else platform.processor() or "cpu",
        "backend": a.backend,
        "num_envs": a.num_envs,
        "steps": a.steps,
        "checkpoint": a.checkpoint,
        "episodes": a.episodes,
    }
    if a.out:
        Path(a.out).write_text(json.dumps({"meta": meta, "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
