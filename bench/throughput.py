"""End-to-end throughput: physics ceiling vs MimicEnv stepping vs full PPO iterations (one run).

    python bench/throughput.py --device cuda --num-envs 4096 8192 16384 --out throughput_h100.json
    python bench/throughput.py --device cpu --backend mjc --num-envs 4 --iters 2 --steps 5   # smoke

For every env count N, on one device:

1. ``physics``: the physics-only ceiling. ``make_backend(backend, N, device, **env_cfg.backend_cfg)``
   (the env's contact/buffer settings), worlds reset to the reference clip at random phases and
   PD-tracking (eq. 6, BeyondMimic gains, torque-clipped) the reference joint positions at the
   current phase; targets updated once per policy step (phase += 20 ms, wrapping at the clip's
   end), ``step(10)`` per policy step (one CUDA graph on warp+cuda, the PD hook inside).
2. ``env``: ``MimicEnv.step`` with fixed-seed random actions ``0.5 randn`` for each variant's task
   (``T1-<Motion>-BeyondMimic``, ``T1-<Motion>-Hybrid``; overrides num_envs/backend/device/motion),
   once per ``--env-modes`` entry: ``graph`` (the whole step replayed as one CUDA graph, the
   default on warp + cuda) and ``eager`` (``cuda_graph=False``: torch ops launched one by one
   around the physics graph).
3. ``train``: the runner ``train.py`` uses (``HybridRunner``: rsl-rl 5.5.1 PPO, Table IV network,
   24 steps/env, TF32 actor / critic matmuls on cuda) built from ``tasks.get_cfgs``, logging to a
   temporary TensorBoard directory as a real run does, on the first env mode that steps (a mode
   whose env fails, e.g. a failed capture, is recorded with its error); ``--warmup-iters``
   untimed iterations, then ``--iters`` timed ones; collection and update times are the runner's
   own ``collect_time`` / ``learn_time`` per iteration (read from its ``logger.log`` call).

Timing: warm-up first (Warp compilation, CUDA-graph capture, first torch launches are never timed);
per policy step, CUDA events recorded between steps without extra syncs (cuda) or
``perf_counter`` (cpu); medians. env-steps/s = N / (s per policy step); for ``train`` it is
N * 24 / (collect + update). ``H/BM`` = HybridMimic time / BeyondMimic time per step;
``of_ceiling`` = env-steps/s / physics env-steps/s.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime
import io
import json
import platform
import statistics
import sys
import time
from pathlib import Path

import torch

# Run as a script, sys.path[0] is bench/; put the repo root first so ``tasks`` is the repo's package
# (an editable install made before tasks/__init__.py existed registers ``tasks`` as a namespace).
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import tasks  # noqa: E402
from hybridmimic_rl.envs import events as E  # noqa: E402
from hybridmimic_rl.envs.commands import MotionTensors  # noqa: E402
from hybridmimic_rl.motion.library import load_motion  # noqa: E402
from hybridmimic_rl.sim import make_backend  # noqa: E402
from robots.t1 import constants as C  # noqa: E402

VARIANTS = ("BeyondMimic", "Hybrid")


def _sync(dev: torch.device) -> None:
    if dev.type == "cuda":
        torch.cuda.synchronize(dev)


def time_steps(fn, steps: int, warmup: int, dev: torch.device) -> list[float]:
    """Seconds of each of ``steps`` calls of ``fn()`` after ``warmup`` untimed calls.

    cuda: one event per step boundary, a single sync at the end (the steps themselves are not
    serialised by the timer); cpu: ``perf_counter`` around each call."""
    for _ in range(warmup):
        fn()
    _sync(dev)
    if dev.type == "cuda":
        ev = [torch.cuda.Event(enable_timing=True) for _ in range(steps + 1)]
        ev[0].record()
        for i in range(steps):
            fn()
            ev[i + 1].record()
        ev[-1].synchronize()
        return [1e-3 * ev[i].elapsed_time(ev[i + 1]) for i in range(steps)]
    out = []
    for _ in range(steps):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def summary(times: list[float], num_envs: int, steps_per_call: int = 1) -> dict:
    med = statistics.median(times)
    return {
        "median_s": med,
        "mean_s": statistics.fmean(times),
        "ms_per_policy_step": 1e3 * med / steps_per_call,
        "env_steps_per_s": num_envs * steps_per_call / med,
        "n_timed": len(times),
    }


# ---------------------------------------------------------------------------------- 1. physics


class ReferencePD:
    """Substep hook ``u = clip(K_P (q_cmd - q) - K_D qd, +-tau_limit)`` on persistent buffers
    (in-place / ``out=`` ops only: graph-capturable, no allocation, no host sync)."""

    def __init__(self, num_envs: int, dev: torch.device) -> None:
        f = dict(dtype=torch.float32, device=dev)
        self.kp = torch.tensor(C.KP_BEYONDMIMIC, **f)
        self.kd = torch.tensor(C.KD_BEYONDMIMIC, **f)
        self.tau = torch.tensor(C.TORQUE_LIMIT, **f)
        self.tau_neg = -self.tau
        self.q_cmd = torch.zeros(num_envs, C.NUM_JOINTS, **f)
        self.u = torch.zeros(num_envs, C.NUM_JOINTS, **f)

    def __call__(self, b) -> None:
        torch.sub(self.q_cmd, b.qpos[:, 7:], out=self.u)
        self.u.mul_(self.kp).addcmul_(self.kd, b.qvel[:, 6:], value=-1.0)
        torch.clamp(self.u, self.tau_neg, self.tau, out=self.u)
        b.ctrl.copy_(self.u)


def bench_physics(args, N: int, env_cfg, **backend_overrides) -> dict:
    """The physics-ceiling row (section 1 of the module docstring); ``backend_overrides`` go to
    ``make_backend`` on top of the env's ``backend_cfg`` (e.g. solver ``iterations``). The row also
    has ``cap_share_<kind>``: the share of world-substeps whose solver stopped at its cap, over
    the warm-up and timed steps."""
    sim = make_backend(args.backend, N, device=args.device, **{**env_cfg.backend_cfg, **backend_overrides})
    dev = sim.device
    motion = MotionTensors(load_motion(args.motion), dev)
    gen = torch.Generator(device=dev).manual_seed(args.seed)
    phase = torch.rand(N, device=dev, generator=gen) * motion.duration
    qpos, qvel = E.reference_qpos_qvel(motion.sample(phase))
    sim.reset(torch.arange(N), qpos, qvel)
    hook = ReferencePD(N, dev)
    hook.q_cmd.copy_(motion.sample(phase).joint_pos)
    sim.set_substep_hook(hook)
    dt, dec = env_cfg.policy_dt, env_cfg.decimation

    def policy_step() -> None:
        sim.step(dec)
        phase.add_(dt).remainder_(motion.duration)
        hook.q_cmd.copy_(motion.sample(phase).joint_pos)

    sim.solver_caps.zero_()
    times = time_steps(policy_step, args.steps, args.warmup, dev)
    bad = sim.check()  # raises SimOverflowError on buffer overflow
    row = summary(times, N)
    row.update(nan_worlds=int(bad.numel()), fallen_worlds=int((sim.qpos[:, 2] < 0.4).sum()))
    caps = sim.solver_caps.sum(0).double().cpu() / (N * (args.steps + args.warmup) * dec)
    row.update({f"cap_share_{k}": float(c) for k, c in zip(sim.solver_cap_kinds, caps, strict=True)})
    sim.set_substep_hook(None)
    return row


# ---------------------------------------------------------------------------------- 2. env


def make_env(args, task_id: str, N: int, mode: str):
    env_cfg, agent_cfg = tasks.get_cfgs(task_id)
    tasks.apply_overrides(
        env_cfg, num_envs=N, backend=args.backend, device=args.device, motion=args.motion,
        cuda_graph=mode == "graph",
    )  # fmt: skip
    from hybridmimic_rl.envs.mimic_env import MimicEnv

    return MimicEnv(env_cfg), agent_cfg, env_cfg


def bench_env(args, env) -> dict:
    dev, N = env.device, env.num_envs
    g = torch.Generator(device=dev).manual_seed(args.seed)
    bank = [0.5 * torch.randn(N, env.num_actions, device=dev, generator=g) for _ in range(8)]
    k = [0]

    def policy_step() -> None:
        env.step(bank[k[0] % len(bank)])
        k[0] += 1

    with torch.inference_mode():
        times = time_steps(policy_step, args.steps, args.warmup, dev)
    return summary(times, N)


# ---------------------------------------------------------------------------------- 3. train


def bench_train(args, env, agent_cfg, env_cfg, task_id: str) -> dict:
    import tempfile

    from hybridmimic_rl.rl.config import runner_dict
    from hybridmimic_rl.rl.overrides import to_plain
    from hybridmimic_rl.rl.runner import HybridRunner

    train_cfg = runner_dict(agent_cfg)
    log_dir = tempfile.mkdtemp(prefix="hm_throughput_")
    with contextlib.redirect_stdout(io.StringIO()):  # rsl-rl prints the models and obs groups
        runner = HybridRunner(
            env, train_cfg, log_dir, str(env.device), task_id=task_id, variant=env.variant,
            env_cfg=to_plain(env_cfg),
        )  # fmt: skip
    per_it: list[tuple[float, float]] = []
    import shutil
    log = runner.logger.log

    def record(**kw) -> None:  # the runner's own per-iteration timings
        per_it.append((kw["collect_time"], kw["learn_time"]))
        log(**kw)

    runner.logger.log = record
    runner.learn(num_learning_iterations=args.warmup_iters)
    _sync(env.device)
    t0 = time.perf_counter()
    runner.learn(num_learning_iterations=args.iters)
    _sync(env.device)
    wall = time.perf_counter() - t0
    shutil.rmtree(log_dir, ignore_errors=True)
    update_ms = update_precision_ms(runner, env.device) if env.device.type == "cuda" else {}
    timed = per_it[args.warmup_iters :]
    steps = train_cfg["num_steps_per_env"]
    collect = statistics.median(c for c, _ in timed)
    update = statistics.median(u for _, u in timed)
    return {
        "num_steps_per_env": steps,
        "collect_s_per_iter": collect,
        "update_s_per_iter": update,
        "iter_s": collect + update,
        "wall_s_per_iter": wall / args.iters,
        "ms_per_policy_step": 1e3 * collect / steps,
        "env_steps_per_s": env.num_envs * steps / (collect + update),
        "collect_env_steps_per_s": env.num_envs * steps / collect,
        "n_timed": len(timed),
        "hidden_dims": list(train_cfg["actor"]["hidden_dims"]),
        "tf32": bool(train_cfg.get("tf32", False)),
        **update_ms,
    }


def update_precision_ms(runner, dev: torch.device, repeats: int = 2) -> dict:
    """The PPO update alone on the last rollout (storage keeps it after ``learn``), fp32 vs TF32
    matmuls side by side: median ms of ``repeats`` synced calls each (it also moves the adaptive
    learning rate; the bench's timed iterations are done by then)."""
    from hybridmimic_rl.rl.runner import tf32_matmul

    out = {}
    for name, on in (("update_ms_fp32", False), ("update_ms_tf32", True)):
        times = []
        for _ in range(repeats):
            _sync(dev)
            t0 = time.perf_counter()
            with tf32_matmul(on):
                runner.alg.update()
            _sync(dev)
            times.append(1e3 * (time.perf_counter() - t0))
        out[name] = statistics.median(times)
    return out


# ---------------------------------------------------------------------------------- driver


def run(args) -> list[dict]:
    rows: list[dict] = []
    base = f"T1-{args.motion_task}"
    for N in args.num_envs:
        env_cfg, _ = tasks.get_cfgs(f"{base}-Hybrid")
        rows.append({"section": "physics", "variant": "-", "mode": "-", "num_envs": N,
                     **bench_physics(args, N, env_cfg)})  # fmt: skip
        print_row(rows[-1])
        for v in args.variants:
            trained = args.skip_train
            for mode in args.env_modes:
                task_id = f"{base}-{v}"
                row = {"section": "env", "variant": v, "mode": mode, "num_envs": N}
                try:
                    env, agent_cfg, cfg = make_env(args, task_id, N, mode)
                    rows.append({**row, **bench_env(args, env)})
                except RuntimeError as err:  # e.g. a failed capture: recorded, the other modes still run
                    print(f"# {v} {mode}: FAILED: {err}", flush=True)
                    rows.append({**row, "error": str(err)})
                    continue
                print_row(rows[-1])
                if not trained:  # training on the first mode that steps
                    train = bench_train(args, env, agent_cfg, cfg, task_id)
                    rows.append({"section": "train", "variant": v, "mode": mode, "num_envs": N, **train})
                    print_row(rows[-1])
                    trained = True
                env.close()
                del env
                if args.device.startswith("cuda"):
                    torch.cuda.empty_cache()
    add_ratios(rows)
    return rows


def add_ratios(rows: list[dict]) -> None:
    """``H_over_BM``: time ratio Hybrid / BeyondMimic (same section, mode, N); ``of_ceiling``:
    env-steps/s / physics ceiling (same N)."""
    key = {(r["section"], r["variant"], r["mode"], r["num_envs"]): r for r in rows if "error" not in r}
    for r in key.values():
        ceil = key.get(("physics", "-", "-", r["num_envs"]))
        if r["section"] != "physics" and ceil is not None:
            r["of_ceiling"] = r["env_steps_per_s"] / ceil["env_steps_per_s"]
        bm = key.get((r["section"], "BeyondMimic", r["mode"], r["num_envs"]))
        if r["variant"] not in ("-", "BeyondMimic") and bm is not None:
            r["H_over_BM"] = bm["env_steps_per_s"] / r["env_steps_per_s"]


HEAD = "{:8} {:12} {:6} {:>7} {:>14} {:>10} {:>11} {:>11} {:>6} {:>10}"


def print_row(r: dict) -> None:
    if "update_ms_fp32" in r:
        fp32, tf32 = r["update_ms_fp32"], r["update_ms_tf32"]
        print(f"#   PPO update alone: fp32 {fp32:.1f} ms, TF32 {tf32:.1f} ms", flush=True)

    def f(k: str, fmt: str) -> str:
        return format(r[k], fmt) if k in r else "-"

    collect = f"{1e3 * r['collect_s_per_iter']:.1f}" if "collect_s_per_iter" in r else "-"
    update = f"{1e3 * r['update_s_per_iter']:.1f}" if "update_s_per_iter" in r else "-"
    print(
        HEAD.format(
            r["section"], r["variant"], r["mode"], r["num_envs"], f("env_steps_per_s", ",.0f"),
            f("ms_per_policy_step", ".2f"), collect, update, f("H_over_BM", ".2f"), f("of_ceiling", ".3f"),
        ),
        flush=True,
    )  # fmt: skip


def device_name(device: str) -> str:
    if device.startswith("cuda"):
        return torch.cuda.get_device_name(torch.device(device))
    return platform.processor() or platform.machine()


def parse(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    p.add_argument("--backend", default="warp", choices=["warp", "mjc"])
    p.add_argument("--num-envs", type=int, nargs="+", default=None, help="4096 8192 16384 (cuda) / 4 16")
    p.add_argument("--motion", default="walk", help="built-in motion name (tasks.MOTIONS value)")
    p.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(tasks.VARIANTS))
    p.add_argument("--steps", type=int, default=None, help="timed policy steps (physics, env); 100 cuda / 10")
    p.add_argument("--warmup", type=int, default=10, help="untimed policy steps first (compile, capture)")
    p.add_argument("--iters", type=int, default=5, help="timed PPO iterations")
    p.add_argument("--warmup-iters", type=int, default=1, help="untimed PPO iterations first")
    p.add_argument("--env-modes", nargs="+", default=None, choices=["graph", "eager"],
                   help="env stepping modes to time (default: graph eager on warp+cuda, eager otherwise); "
                        "training runs on the first")  # fmt: skip
    p.add_argument("--skip-train", action="store_true")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None, help="write meta + rows as JSON here")
    a = p.parse_args(argv)
    cuda = a.device.startswith("cuda")
    a.num_envs = a.num_envs or ([4096, 8192, 16384] if cuda else [4, 16])
    a.steps = a.steps or (100 if cuda else 10)
    a.env_modes = a.env_modes or (["graph", "eager"] if cuda and a.backend == "warp" else ["eager"])
    if "graph" in a.env_modes and not (cuda and a.backend == "warp"):
        raise SystemExit("--env-modes graph needs --device cuda --backend warp")
    names = {v: k for k, v in tasks.MOTIONS.items()}
    if a.motion not in names:
        raise SystemExit(f"--motion {a.motion!r}: not a built-in motion; choose one of {sorted(names)}")
    a.motion_task = names[a.motion]
    for k in ("steps", "iters", "warmup_iters"):
        if getattr(a, k) < 1:
            raise SystemExit(f"--{k.replace('_', '-')} must be >= 1, got {getattr(a, k)}")
    return a


def main(argv=None) -> list[dict]:
    a = parse(argv)
    print(f"# throughput on {a.device} ({device_name(a.device)}), backend={a.backend}, motion={a.motion}, "
          f"{a.steps} timed steps after {a.warmup}, {a.iters} PPO iterations after {a.warmup_iters}")
    print("# ms/step: median per policy step (train: collection time / 24); collect/update: ms per iteration")
    print(HEAD.format("section", "variant", "mode", "N", "env-steps/s", "ms/step", "collect ms", "update ms",
                      "H/BM", "of_ceil"))  # fmt: skip
    rows = run(a)
    print("# all rows (with ratios):")
    for r in rows:
        if "error" not in r:
            print_row(r)
    if a.out:
        meta = {
            "date": datetime.date.today().isoformat(),
            "device": a.device,
            "device_name": device_name(a.device),
            "backend": a.backend,
            "motion": a.motion,
            "torch": torch.__version__,
            "args": {k: v for k, v in vars(a).items() if not k.startswith("motion_")},
        }
        with open(a.out, "w") as f:
            json.dump({"meta": meta, "rows": rows}, f, indent=2)
        print(f"# wrote {a.out}")
    return rows


if __name__ == "__main__":
    main()
