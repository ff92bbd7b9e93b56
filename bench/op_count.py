"""Torch operator calls per ``MimicEnv.step`` outside the physics: a device-independent proxy of
the host-side cost of the env's torch work (on a GPU each call is at least one launch with its
Python dispatch, a few µs each).

    python bench/op_count.py                                  # BeyondMimic and Hybrid, 16 envs, mjc, cpu
    python bench/op_count.py --tasks T1-Kick-Hybrid --steps 10 --top 20

Counts every aten call made inside ``env.step`` except those inside ``sim.step`` and
``sim.reset_masked`` (the captured physics / reset graphs on warp+cuda) and except pure view /
metadata ops (``view``, ``slice``, ``select``, ``unsqueeze``, ``expand``, ``unbind``, ...), with
``TorchDispatchMode``. A reset is forced in one env every step, as happens on the GPU at training
sizes (on the cpu the env skips drawing reset states when no env is done). ``--top`` lists the
repository functions that issue the most calls (innermost ``hybridmimic_rl`` frame).
"""

from __future__ import annotations

import argparse
import collections
import sys
import traceback
from pathlib import Path

import torch
from torch.utils._python_dispatch import TorchDispatchMode

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # ``tasks`` from the repo (see bench/throughput.py)
import tasks  # noqa: E402

VIEW_OPS = ("view", "slice", "select", "unsqueeze", "expand", "alias", "detach", "t.default", "transpose",
            "unbind", "split")  # fmt: skip


class OpCounter(TorchDispatchMode):
    """Counts non-view aten calls while ``on``; ``where`` per innermost repository frame."""

    def __init__(self, with_sites: bool) -> None:
        super().__init__()
        self.n, self.on, self.with_sites = 0, True, with_sites
        self.where: collections.Counter[str] = collections.Counter()

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        if self.on and not any(k in str(func) for k in VIEW_OPS):
            self.n += 1
            if self.with_sites:
                frames = [f for f in traceback.extract_stack() if "/hybridmimic_rl/" in f.filename]
                if frames:
                    f = frames[-1]
                    self.where[f"{f.filename.split('hybridmimic_rl/')[1]}:{f.name}"] += 1
        return func(*args, **(kwargs or {}))


def count_outside_physics(env, counter: OpCounter) -> None:
    """Instrument ``env`` for :class:`OpCounter`: a reset forced in env 0 every step (as on the GPU,
    where some env resets every step), and the ops inside ``sim.step`` / ``sim.reset_masked`` (the
    physics, a captured graph on warp + cuda) not counted."""
    reset_masked, sim_step, sim_reset = env._reset_masked, env.sim.step, env.sim.reset_masked

    def forced_reset(done, pushes):
        done = done.clone()
        done[0] = True
        return reset_masked(done, pushes)

    def outside(fn):
        def wrapped(*args, **kwargs):
            counter.on = False
            try:
                return fn(*args, **kwargs)
            finally:
                counter.on = True

        return wrapped

    env._reset_masked = forced_reset
    env.sim.step, env.sim.reset_masked = outside(sim_step), outside(sim_reset)


def count(task: str, num_envs: int, steps: int, warmup: int, top: int) -> tuple[float, list]:
    env = tasks.make(task, num_envs=num_envs, backend="mjc", device="cpu")
    counter = OpCounter(with_sites=top > 0)
    count_outside_physics(env, counter)
    gen = torch.Generator().manual_seed(0)
    act = lambda: 0.5 * torch.randn(env.num_envs, env.num_actions, generator=gen)  # noqa: E731
    for _ in range(warmup):
        env.step(act())
    with counter:
        for _ in range(steps):
            env.step(act())
    env.close()
    return counter.n / steps, [(k, v / steps) for k, v in counter.where.most_common(top)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tasks", nargs="+", default=["T1-Walk-BeyondMimic", "T1-Walk-Hybrid"])
    ap.add_argument("--num-envs", type=int, default=16)
    ap.add_argument("--steps", type=int, default=5)
    ap.add_argument("--warmup", type=int, default=3)
    ap.add_argument("--top", type=int, default=0, help="list the N functions issuing the most calls")
    args = ap.parse_args()
    torch.set_num_threads(1)
    for task in args.tasks:
        n, sites = count(task, args.num_envs, args.steps, args.warmup, args.top)
        print(f"{task}: {n:.1f} non-view torch ops per env step outside the physics")
        for site, k in sites:
            print(f"   {k:7.1f}  {site}")


if __name__ == "__main__":
    main()
