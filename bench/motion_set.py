"""Cost of a motion set against the single-clip task: torch ops per env step and step time.

    python bench/motion_set.py                                   # cpu, mjc, 64 envs: op counts + step time
    python bench/motion_set.py --device cuda --num-envs 8192 --out motion_set_h100.json
    python bench/motion_set.py --single T1-Kick-Hybrid --set T1-Paper7-Hybrid --steps 50

Issue 25's target: a 7-clip set at 8192 envs costs < 5 % more step time than the single-clip task.
Three envs, built with the same overrides and stepped with the same fixed-seed random actions
``0.5 randn``:

* ``single``: the single-clip task (default ``T1-Walk-Hybrid``);
* ``same7``: that task on a set of 7 copies of its own clip (a temporary set file, weight 1 each):
  the motion-set machinery's own cost, the physics doing the same motion;
* ``set``: the set task (default ``T1-Paper7-Hybrid``: the paper's seven motions, the same
  variant), whose step time also differs by what the seven motions ask of the physics.

A reset is forced in one env every step for the op counts (``bench/op_count.py``'s rule, as
happens at training sizes), so the reset path is in every counted step.

* ``ops``: non-view aten calls per ``env.step`` outside the physics (``bench/op_count.py``'s
  counter: ``sim.step`` and ``sim.reset_masked`` excluded), the env stepped eagerly
  (``cuda_graph=False``: under a captured graph nothing dispatches). On a GPU each is at least one
  launch in an eager step; in the whole-step graph they are kernels of the replay.
* ``step``: median seconds per ``env.step`` after ``--warmup`` steps (cuda: CUDA events between
  steps, one sync at the end; cpu: ``perf_counter``), in the env's default mode (the whole step as
  one CUDA graph on warp + cuda; eager otherwise), with the forced reset off (the env as it trains).
  ``--repeats`` alternates the envs that many times and keeps each one's best median (the
  machine's other load cancels out of the ratio). ``--stub-physics``: ``sim.step`` does nothing,
  so the time is the env's torch work alone (a CPU measurement of what the set adds to it; the
  state stands still: resets come from time-outs and terminations of the frozen state).

Prints one line per task and the ratios; ``--out`` writes JSON.
"""

from __future__ import annotations

import argparse
import datetime
import json
import platform
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the repo's ``tasks`` (bench/throughput.py)
from op_count import OpCounter, count_outside_physics  # noqa: E402
from throughput import summary, time_steps  # noqa: E402

import tasks  # noqa: E402


def make(task: str, args, graph: bool | None):
    task, motion = task if isinstance(task, tuple) else (task, None)
    kw = {"num_envs": args.num_envs, "backend": args.backend, "device": args.device}
    if motion is not None:
        kw["motion"] = motion
    if graph is not None:
        kw["cuda_graph"] = graph
    return tasks.make(task, **kw)


def actions(env, seed: int = 0) -> list[torch.Tensor]:
    g = torch.Generator(device=env.device).manual_seed(seed)
    shape = (env.num_envs, env.num_actions)
    return [0.5 * torch.randn(shape, device=env.device, generator=g) for _ in range(8)]


def count_ops(task: str, args) -> dict:
    """Non-view torch ops per step outside the physics (eager), a reset forced in env 0."""
    env = make(task, args, graph=False)
    counter = OpCounter(with_sites=False)
    count_outside_physics(env, counter)
    bank = actions(env)
    for i in range(args.warmup):
        env.step(bank[i % len(bank)])
    with counter:
        for i in range(args.op_steps):
            env.step(bank[i % len(bank)])
    out = {"ops_per_step": counter.n / args.op_steps, "clips": len(env.clip_names),
           "frames": env.motion.num_frames}  # fmt: skip
    env.close()
    return out


def step_time(env, args) -> dict:
    if args.stub_physics:
        env.sim.step = lambda *_a, **_k: None
    bank = actions(env)
    k = [0]

    def step() -> None:
        env.step(bank[k[0] % len(bank)])
        k[0] += 1

    with torch.inference_mode():
        return summary(time_steps(step, args.steps, args.warmup, env.device), env.num_envs)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--single", default="T1-Walk-Hybrid", help="the single-clip task")
    ap.add_argument("--set", dest="set_task", default="T1-Paper7-Hybrid", help="the motion-set task")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--backend", default=None, help="default: warp on cuda, mjc on cpu")
    ap.add_argument("--num-envs", type=int, default=None, help="default: 8192 on cuda, 64 on cpu")
    ap.add_argument("--steps", type=int, default=None, help="timed steps (default: 200 cuda, 20 cpu)")
    ap.add_argument("--warmup", type=int, default=5)
    ap.add_argument("--op-steps", type=int, default=5, help="steps whose ops are counted")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--no-time", action="store_true", help="op counts only")
    ap.add_argument("--stub-physics", action="store_true", help="time the torch work only (no sim.step)")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    cuda = args.device.startswith("cuda")
    args.backend = args.backend or ("warp" if cuda else "mjc")
    args.num_envs = args.num_envs or (8192 if cuda else 64)
    args.steps = args.steps or (200 if cuda else 20)
    if not cuda:
        torch.set_num_threads(1)
    import tempfile

    clip = tasks.get_cfgs(args.single)[0].command.motion
    same7 = Path(tempfile.mkdtemp(prefix="hm_motion_set_")) / "same7.yaml"
    same7.write_text("clips:\n" + "".join(f"  - {{motion: {clip}, name: c{i}}}\n" for i in range(7)))
    pair = {"single": args.single, "same7": (args.single, str(same7)), "set": args.set_task}
    res: dict = {"args": vars(args), "date": datetime.datetime.now(datetime.timezone.utc).isoformat(),
                 "host": platform.node(), "torch": torch.__version__,
                 "gpu": torch.cuda.get_device_name(args.device) if cuda else None}  # fmt: skip
    label = {role: f"{role} ({t if isinstance(t, str) else t[0] + ' x7'})" for role, t in pair.items()}
    for role, task in pair.items():
        res[role] = {"task": task if isinstance(task, str) else f"{task[0]} motion={task[1]}",
                     **count_ops(task, args)}  # fmt: skip
        r = res[role]
        print(f"{label[role]}: {r['ops_per_step']:.1f} non-view torch ops per env step outside the physics "
              f"({r['clips']} clip(s), {r['frames']} frames)", flush=True)  # fmt: skip
    for role in ("same7", "set"):
        r = res[f"ops_ratio_{role}"] = res[role]["ops_per_step"] / res["single"]["ops_per_step"]
        print(f"ops: {role} / single = {r:.4f} ({100 * (r - 1):+.2f} %)")
    if not args.no_time:
        envs = {role: make(task, args, graph=None) for role, task in pair.items()}
        best: dict[str, dict] = {}
        for _ in range(args.repeats):
            for role, env in envs.items():
                row = step_time(env, args)
                if role not in best or row["median_s"] < best[role]["median_s"]:
                    best[role] = row
        for role, env in envs.items():
            res[role]["step"] = best[role]
            res[role]["cuda_graph"] = env._graph is not None
            print(f"{label[role]}: {1e3 * best[role]['median_s']:.3f} ms per step ({args.num_envs} envs, "
                  f"{args.backend} on {args.device}, graph {res[role]['cuda_graph']})")  # fmt: skip
            env.close()
        for role in ("same7", "set"):
            r = res[f"step_ratio_{role}"] = best[role]["median_s"] / best["single"]["median_s"]
            print(f"step time: {role} / single = {r:.4f} ({100 * (r - 1):+.2f} %)")
    if args.out:
        Path(args.out).write_text(json.dumps(res, indent=2))
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
