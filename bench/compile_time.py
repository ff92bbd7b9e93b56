"""How long a fresh process takes before its first env step, and what Warp's kernel cache holds.

    python bench/compile_time.py --device cuda --out cold.json   # first run on a fresh machine
    python bench/compile_time.py --device cuda --out warm.json   # again, in a new process

Times, in one process, each stage of bringing up the training env of ``--task`` (the warp
backend, ``--num-envs`` worlds): ``wp.init``, building ``MimicEnv`` (mujoco_warp's model/data and
the first ``step1``: its kernels are compiled or loaded here), the first env step (step2, the
controller and contact kernels), the second (still eager on cuda: ``StepGraph``'s warm-up), the
third (the whole-step CUDA graph's capture on cuda) and a fourth (a plain replay); ``ready_s`` is
everything before the fourth. It also records the size and file
count of Warp's kernel cache (``wp.config.kernel_cache_dir``) before and after.

On a fresh machine the first run compiles every kernel (docs/PERF.md: 75-145 s); a second run in a
new process loads them from the cache. The difference is what carrying the cache to the next
fresh machine could save, against the cost of carrying its size (docs/RESULTS.md, issue 15 item 2).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def cache_stats(path: str) -> dict:
    """Bytes and files under the kernel cache folder (0 / 0 if it does not exist yet)."""
    n_bytes = n_files = 0
    for root, _, files in os.walk(path):
        for f in files:
            try:
                n_bytes += os.path.getsize(os.path.join(root, f))
                n_files += 1
            except OSError:
                pass
    return {"bytes": n_bytes, "files": n_files}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", default="T1-Walk-Hybrid")
    p.add_argument("--num-envs", type=int, default=64)
    p.add_argument("--device", default="cuda")
    p.add_argument("--out", type=Path, required=True, help="JSON written here")
    a = p.parse_args()
    t_start = time.perf_counter()
    stages: dict[str, float] = {}

    def stage(name: str, t0: float) -> float:
        if a.device.startswith("cuda"):
            torch.cuda.synchronize()
        t = time.perf_counter()
        stages[name] = round(t - t0, 3)
        print(f"[compile_time] {name}: {stages[name]:.2f} s", flush=True)
        return t

    import warp as wp

    import tasks

    t = stage("imports_s", t_start)  # warp, mujoco_warp, the env and task modules (torch is loaded)
    wp.config.quiet = True
    wp.init()
    cache_dir = str(wp.config.kernel_cache_dir)
    before = cache_stats(cache_dir)
    t = stage("wp_init_s", t)
    env = tasks.make(a.task, num_envs=a.num_envs, device=a.device, backend="warp")
    t = stage("env_build_s", t)
    g = torch.Generator(device=env.device).manual_seed(0)
    names = ("first_step_s", "second_step_s", "third_step_s", "fourth_step_s")
    acts = [0.3 * torch.randn(env.num_envs, env.num_actions, device=env.device, generator=g) for _ in names]
    with torch.inference_mode():
        for k, name in enumerate(names):
            env.step(acts[k])
            t = stage(name, t)
    after = cache_stats(cache_dir)
    res = {
        "bench": "compile_time",
        "date_utc": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%MZ"),
        "device": torch.cuda.get_device_name(0) if a.device.startswith("cuda") else "cpu",
        "task": a.task,
        "num_envs": a.num_envs,
        "warp": wp.__version__,
        "cuda_graph": bool(env.cfg.uses_cuda_graph),
        "stages_s": stages,
        "ready_s": round(sum(v for k, v in stages.items() if k != "fourth_step_s"), 3),
        "kernel_cache_dir": cache_dir,
        "cache_before": before,
        "cache_after": after,
    }
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(res, indent=2) + "\n")
    mib = (before["bytes"] / 2**20, after["bytes"] / 2**20)
    print(f"[compile_time] ready (up to the first replay) in {res['ready_s']:.1f} s; kernel cache "
          f"{mib[0]:.1f} -> {mib[1]:.1f} MiB ({after['files']} files)")  # fmt: skip


if __name__ == "__main__":
    main()
