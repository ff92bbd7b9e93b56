"""Where the time of one *eager* ``MimicEnv.step`` goes (``cuda_graph=False``: a captured step has
no phases to wrap): per-phase wall time with a device sync at each phase boundary (so each phase's
GPU work is charged to it; the total is a little above the unsynchronised step).

    python bench/step_breakdown.py --device cuda --num-envs 8192 --tasks T1-Walk-BeyondMimic T1-Walk-Hybrid
    python bench/step_breakdown.py --device cpu --backend mjc --num-envs 4 --steps 3 --warmup 2   # smoke

Phases (the env's own methods, wrapped; anything not wrapped is ``other``): ``physics``
(``sim.step``, the captured substep graph), ``reference`` (``_update_reference``),
``termination_terms``, ``health_check`` (``_backend_check``, every ``check_interval`` steps),
``rewards`` (``reward_terms``), ``episode_stats``, ``resets_pushes`` (``_reset_masked``: masked
resets + pushes, one ``sim.reset_masked``), ``observations`` (``_compute_obs``), ``episode_log``
(the one device -> host copy). Also: mean envs reset per step, and the physics of the same
backend stepped alone (``physics_alone``: ``sim.step`` on the env's current state, no env work)
to separate dearer physics (falling robots) from env overhead. Random actions ``0.5 randn``.
"""

from __future__ import annotations

import argparse
import collections
import json
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import tasks  # noqa: E402

PHASES = {
    "physics": ("sim", "step"),
    "reference": (None, "_update_reference"),
    "health_check": (None, "_backend_check"),
    "termination_terms": (None, "termination_terms"),
    "rewards": (None, "reward_terms"),
    "episode_stats": (None, "_episode_stats"),
    "resets_pushes": (None, "_reset_masked"),
    "episode_log": (None, "_episode_log"),
    "observations": (None, "_compute_obs"),
}


def _sync(dev: torch.device) -> None:
    if dev.type == "cuda":
        torch.cuda.synchronize(dev)


def instrument(env, acc: collections.Counter, counts: collections.Counter):
    """Wrap the env's phase methods with synced timers; returns a function that undoes it."""
    dev, undo, depth = env.device, [], [0]

    for name, (attr, meth) in PHASES.items():
        owner = env.sim if attr == "sim" else env
        orig = getattr(owner, meth)

        def wrapped(*a, __orig=orig, __name=name, **kw):
            if depth[0]:  # nested (e.g. _update_reference inside _reset_masked): charge the outer one
                return __orig(*a, **kw)
            depth[0] += 1
            _sync(dev)
            t0 = time.perf_counter()
            try:
                out = __orig(*a, **kw)
                _sync(dev)
            finally:
                depth[0] -= 1
            acc[__name] += time.perf_counter() - t0
            if __name == "resets_pushes":
                counts["reset_envs"] += int(a[0].sum())
            return out

        setattr(owner, meth, wrapped)
        undo.append((owner, meth))

    def restore():
        for owner, meth in undo:
            delattr(owner, meth)  # drop the instance attribute: the class method shows again

    return restore


def breakdown(task: str, args) -> dict:
    env = tasks.make(task, num_envs=args.num_envs, backend=args.backend, device=args.device, cuda_graph=False)
    dev, N = env.device, env.num_envs
    g = torch.Generator(device=dev).manual_seed(0)
    actions = [0.5 * torch.randn(N, env.num_actions, device=dev, generator=g) for _ in range(8)]
    with torch.inference_mode():
        for i in range(args.warmup):
            env.step(actions[i % 8])
        acc, counts = collections.Counter(), collections.Counter()
        restore = instrument(env, acc, counts)
        _sync(dev)
        total = 0.0
        for i in range(args.steps):
            t0 = time.perf_counter()
            env.step(actions[i % 8])
            _sync(dev)
            total += time.perf_counter() - t0
        restore()
        _sync(dev)  # physics alone on the env's state (robots as they are: fallen, pushed ...)
        t0 = time.perf_counter()
        for _ in range(args.steps):
            env.sim.step(env.cfg.decimation)
        _sync(dev)
        alone = (time.perf_counter() - t0) / args.steps
        _sync(dev)  # unsynchronised env step (as in training), for comparison with the synced total
        t0 = time.perf_counter()
        for i in range(args.steps):
            env.step(actions[i % 8])
        _sync(dev)
        free = (time.perf_counter() - t0) / args.steps
    env.close()
    ms = {k: 1e3 * v / args.steps for k, v in acc.items()}
    ms["other"] = 1e3 * total / args.steps - sum(ms.values())
    return {
        "task": task,
        "num_envs": N,
        "device": str(dev),
        "steps": args.steps,
        "ms_per_step_synced": 1e3 * total / args.steps,
        "ms_per_step_unsynced": 1e3 * free,
        "ms_physics_alone": 1e3 * alone,
        "phases_ms": ms,
        "reset_envs_per_step": counts["reset_envs"] / args.steps,
    }


def main(argv=None) -> list[dict]:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    p.add_argument("--backend", default="warp", choices=["warp", "mjc"])
    p.add_argument("--tasks", nargs="+", default=["T1-Walk-BeyondMimic", "T1-Walk-Hybrid"])
    p.add_argument("--num-envs", type=int, default=None, help="8192 (cuda) / 4")
    p.add_argument("--steps", type=int, default=30)
    p.add_argument("--warmup", type=int, default=10)
    p.add_argument("--out", default=None, help="write the rows as JSON")
    a = p.parse_args(argv)
    a.num_envs = a.num_envs or (8192 if a.device.startswith("cuda") else 4)
    rows = []
    for t in a.tasks:
        r = breakdown(t, a)
        rows.append(r)
        print(
            f"# {t} N={r['num_envs']} {r['device']}: synced {r['ms_per_step_synced']:.2f} ms/step, "
            f"unsynced {r['ms_per_step_unsynced']:.2f}, physics alone {r['ms_physics_alone']:.2f}; "
            f"resets {r['reset_envs_per_step']:.1f} envs/step"
        )
        for k, v in sorted(r["phases_ms"].items(), key=lambda kv: -kv[1]):
            print(f"  {k:18s} {v:8.3f} ms")
    if a.out:
        Path(a.out).write_text(json.dumps(rows, indent=2))
    return rows


if __name__ == "__main__":
    main()
