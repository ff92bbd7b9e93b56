"""Where does ``MimicEnv.step`` wait for the GPU? Host-sync sites and a torch.profiler table.

    python bench/profile_step.py --device cuda --num-envs 8192 --task T1-Walk-Hybrid --steps 20
    python bench/profile_step.py --device cpu --backend mjc --num-envs 4 --steps 3     # smoke

1. Sync sites (cuda only): ``torch.cuda.set_sync_debug_mode("warn")`` during ``--steps`` env steps
   with random actions ``0.5 randn`` after ``--warmup`` steps; every torch operation that blocks the
   host (``.item()``, ``nonzero``, device -> host copies, ...) is reported with the innermost
   repository frame that caused it, counted per step. Warp's own host copies (``array.numpy()`` in
   ``backend.check()``) are not torch operations and do not show here: they run every
   ``terminations.check_interval`` steps.
2. ``torch.profiler`` over the same number of steps: the top ops by self CPU / CUDA time.

Eager stepping (``cuda_graph=False``) by default, where each op shows; ``--graph`` profiles the
captured whole-step graph instead (one replay per step).
"""

from __future__ import annotations

import argparse
import collections
import sys
import traceback
import warnings
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # ``tasks`` from the repo (see bench/throughput.py)
import tasks  # noqa: E402


def repo_frame(stack: list[traceback.FrameSummary]) -> str:
    """Innermost frame inside the repository (not the venv, not this script)."""
    for fr in reversed(stack):
        p = Path(fr.filename).resolve()
        if ROOT in p.parents and ".venv" not in p.parts and p != Path(__file__).resolve():
            return f"{p.relative_to(ROOT)}:{fr.lineno} {fr.line}"
    return "<outside the repository>"


def sync_sites(env, actions, steps: int) -> collections.Counter:
    sites: collections.Counter = collections.Counter()

    def show(message, category, filename, lineno, file=None, line=None):
        sites[repo_frame(traceback.extract_stack()[:-1])] += 1

    with warnings.catch_warnings():  # restores showwarning / filters on exit
        warnings.simplefilter("always")
        warnings.showwarning = show
        torch.cuda.set_sync_debug_mode("warn")
        try:
            for i in range(steps):
                env.step(actions[i % len(actions)])
        finally:
            torch.cuda.set_sync_debug_mode("default")
    return sites


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    p.add_argument("--backend", default="warp", choices=["warp", "mjc"])
    p.add_argument("--task", default="T1-Walk-Hybrid")
    p.add_argument("--num-envs", type=int, default=None, help="8192 (cuda) / 4")
    p.add_argument("--steps", type=int, default=20)
    p.add_argument("--warmup", type=int, default=10)
    p.add_argument("--rows", type=int, default=25, help="profiler table rows")
    p.add_argument("--graph", action="store_true", help="profile the captured step (default: eager)")
    a = p.parse_args(argv)
    N = a.num_envs or (8192 if a.device.startswith("cuda") else 4)
    env = tasks.make(a.task, num_envs=N, backend=a.backend, device=a.device, cuda_graph=a.graph)
    g = torch.Generator(device=env.device).manual_seed(0)
    actions = [0.5 * torch.randn(N, env.num_actions, device=env.device, generator=g) for _ in range(8)]
    with torch.inference_mode():
        for i in range(a.warmup):
            env.step(actions[i % len(actions)])
        if env.device.type == "cuda":
            torch.cuda.synchronize()
            sites = sync_sites(env, actions, a.steps)
            print(f"# host-sync sites in MimicEnv.step ({a.task}, N={N}, per step, {a.steps} steps)")
            for site, n in sites.most_common():
                print(f"{n / a.steps:6.2f}  {site}")
            if not sites:
                print("  none reported by torch")
        acts = [torch.profiler.ProfilerActivity.CPU]
        if env.device.type == "cuda":
            acts.append(torch.profiler.ProfilerActivity.CUDA)
        with torch.profiler.profile(activities=acts) as prof:
            for i in range(a.steps):
                env.step(actions[i % len(actions)])
            if env.device.type == "cuda":
                torch.cuda.synchronize()
    key = "self_cuda_time_total" if env.device.type == "cuda" else "self_cpu_time_total"
    print(f"# torch.profiler, {a.steps} steps, sorted by {key}")
    print(prof.key_averages().table(sort_by=key, row_limit=a.rows))


if __name__ == "__main__":
    main()
