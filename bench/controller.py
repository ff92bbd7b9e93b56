"""Benchmark: centroidal controller time per 500 Hz tick vs one physics substep (same run).

Implementations: torch eager, torch.compile (reported as an error row if it fails), the Warp
kernels of ``CentroidalWarp`` for each ``--layouts`` (split: assemble / solve / torque kernels;
fused: one thread per world) x ``--block-dims``, incl. the PD sum (10 ticks replayed from one
captured CUDA graph on cuda, time / 10). Physics: ``make_backend('warp')`` stepping 10 substeps
per call (one CUDA graph on cuda) with (a) a PD-only hook and (b) the Warp controller + PD in the
hook (the first layout / block size). Medians after warm-up.

    python bench/controller.py --device cuda --sizes 1024 4096 8192 16384 --out bench_controller.json
    python bench/controller.py --device cpu --sizes 4 16 --iters 5        # sanity check
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time

import numpy as np
import torch
import warp as wp

from hybridmimic_rl.control import CentroidalParams, ControllerCommand, ControllerState, centroidal_torch
from hybridmimic_rl.control.centroidal_warp import CentroidalWarp
from robots.t1.constants import DEFAULT_QPOS, KD_HYBRID, KP_HYBRID, NUM_DOF, NUM_JOINTS

NSUB = 10


def timeit(fn, iters: int, warmup: int, device: str, per_call: int = 1) -> float:
    """Median wall time of ``fn()`` in ms divided by ``per_call`` (CUDA events on cuda)."""
    for _ in range(warmup):
        fn()
    times = []
    cuda = device.startswith("cuda")
    for _ in range(iters):
        if cuda:
            a, b = torch.cuda.Event(enable_timing=True), torch.cuda.Event(enable_timing=True)
            a.record()
            fn()
            b.record()
            b.synchronize()
            times.append(a.elapsed_time(b))
        else:
            t0 = time.perf_counter()
            fn()
            wp.synchronize()
            times.append(1e3 * (time.perf_counter() - t0))
    return statistics.median(times) / per_call


def policy_inputs(N: int, device: str, seed: int = 0) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    rnd = lambda *s, scale=1.0: (scale * torch.randn(*s, generator=g)).to(device)  # noqa: E731
    return {
        "xdot_cmd": rnd(N, 6, scale=0.3),
        "u_ref": rnd(N, NUM_JOINTS, scale=5.0),
        "w": rnd(N, 2, scale=2.0),
        "q_cmd": torch.as_tensor(DEFAULT_QPOS[7:], dtype=torch.float32).repeat(N, 1).to(device),
    }


class Inputs:
    """Persistent controller inputs read from the backend's views (r and xdot assembled in place)."""

    def __init__(self, sim, pol):
        N = sim.nworld
        self.sim, self.pol = sim, pol
        self.r = torch.zeros(N, 2, 3, device=sim.device)
        self.xdot = torch.zeros(N, 6, device=sim.device)
        self.refresh()

    def refresh(self) -> None:
        s = self.sim
        torch.sub(s.foot_pos, s.com_pos[:, None], out=self.r)
        self.xdot[:, :3].copy_(s.com_vel)
        self.xdot[:, 3:].copy_(s.base_ang_vel_w)

    def typed(self) -> tuple[ControllerState, ControllerCommand]:
        s, p = self.sim, self.pol
        state = ControllerState(J=s.foot_jac, H=s.qfrc_bias, r=self.r, m=s.total_mass, I_c=s.inertia_com,
                                xdot=self.xdot)  # fmt: skip
        return state, ControllerCommand(u_ref=p["u_ref"], w=p["w"], xdot_cmd=p["xdot_cmd"], q_cmd=p["q_cmd"])


def bench_size(N: int, args) -> dict:
    from hybridmimic_rl.sim import make_backend

    dev = args.device
    params = CentroidalParams()
    sim = make_backend("warp", N, device=dev)
    ids = torch.arange(N)
    q0 = torch.as_tensor(DEFAULT_QPOS, dtype=torch.float32).repeat(N, 1)
    sim.reset(ids, q0, torch.zeros(N, NUM_DOF))
    pol = policy_inputs(N, str(sim.device))
    inp = Inputs(sim, pol)
    state, cmd = inp.typed()
    row: dict = {"nworld": N}

    row["torch_eager_ms"] = timeit(lambda: centroidal_torch(state, cmd, params), args.iters, args.warmup, dev)
    if args.compile:
        try:
            comp = torch.compile(centroidal_torch, dynamic=False)
            comp(state, cmd, params)
            row["torch_compile_ms"] = timeit(lambda: comp(state, cmd, params), args.iters, args.warmup, dev)
        except Exception as err:  # report, do not hide: the table shows the failure
            row["torch_compile_error"] = f"{type(err).__name__}: {str(err).splitlines()[0][:120]}"

    pd_kw = dict(qpos=sim.qpos, qvel=sim.qvel, ctrl=sim.ctrl)
    for layout in args.layouts:  # the first layout / block size is used below and reported as warp_kernel_ms
        for bd in args.block_dims:
            ctl_bd = CentroidalWarp(N, params, dev, K_P=KP_HYBRID, K_D=KD_HYBRID, block_dim=bd, layout=layout)
            ctl_bd.launch(state, cmd, **pd_kw)
            wp.synchronize()
            if dev.startswith("cuda"):
                with wp.ScopedCapture(device=dev) as cap:
                    for _ in range(NSUB):
                        ctl_bd.launch(state, cmd, **pd_kw)
                t = timeit(lambda: wp.capture_launch(cap.graph), args.iters, args.warmup, dev, NSUB)  # noqa: B023
            else:
                t = timeit(lambda: ctl_bd.launch(state, cmd, **pd_kw), args.iters, args.warmup, dev)  # noqa: B023
            row[f"warp_{layout}_bd{bd}_ms"] = t
    first = f"warp_{args.layouts[0]}_bd{args.block_dims[0]}_ms"
    row["warp_kernel_ms"] = row[first]
    ctl = CentroidalWarp(
        N, params, dev, K_P=KP_HYBRID, K_D=KD_HYBRID, block_dim=args.block_dims[0], layout=args.layouts[0]
    )

    kp = torch.as_tensor(KP_HYBRID, dtype=torch.float32, device=sim.device)
    kd = torch.as_tensor(KD_HYBRID, dtype=torch.float32, device=sim.device)
    tmp = torch.zeros(N, NUM_JOINTS, device=sim.device)

    def pd_hook(s):  # u = K_P (q_cmd - q) - K_D qd, in place (graph-safe)
        torch.sub(pol["q_cmd"], s.qpos[:, 7:], out=tmp)
        torch.mul(tmp, kp, out=s.ctrl)
        torch.addcmul(s.ctrl, s.qvel[:, 6:], kd, value=-1.0, out=s.ctrl)

    def hybrid_hook(s):
        inp.refresh()
        ctl.launch(state, cmd, **pd_kw)

    for name, hook in (("physics_pd_substep_ms", pd_hook), ("physics_hybrid_substep_ms", hybrid_hook)):
        sim.reset(ids, q0, torch.zeros(N, NUM_DOF))
        sim.set_substep_hook(hook)
        sim.step(NSUB)  # capture / compile outside the timing
        row[name] = timeit(lambda: sim.step(NSUB), args.iters, max(1, args.warmup // 5), dev, NSUB)
        bad = sim.check()
        row[name.replace("_ms", "_nan_worlds")] = int(len(bad))
    row["controller_overhead_pct"] = 100.0 * (
        row["physics_hybrid_substep_ms"] / row["physics_pd_substep_ms"] - 1
    )
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    ap.add_argument("--sizes", type=int, nargs="+", default=[1024, 4096, 8192, 16384])
    ap.add_argument("--iters", type=int, default=50)
    ap.add_argument("--warmup", type=int, default=10)
    ap.add_argument("--no-compile", dest="compile", action="store_false", help="skip torch.compile")
    ap.add_argument("--block-dims", type=int, nargs="+", default=[64],
                    help="CUDA block sizes to time the kernel with (first: used for the physics rows)")
    ap.add_argument("--layouts", nargs="+", default=["fused", "split", "split_rhs"],
                    choices=["split", "split_rhs", "fused"],
                    help="CentroidalWarp layouts to time (first: used for the physics rows)")
    ap.add_argument("--out", help="write the rows as JSON here")
    args = ap.parse_args()
    wp.init()
    rows = [bench_size(N, args) for N in args.sizes]
    cols = [
        "nworld",
        "torch_eager_ms",
        "torch_compile_ms",
        "warp_kernel_ms",
        "physics_pd_substep_ms",
        "physics_hybrid_substep_ms",
        "controller_overhead_pct",
    ]
    if len(args.block_dims) * len(args.layouts) > 1:
        cols += [f"warp_{lay}_bd{bd}_ms" for lay in args.layouts for bd in args.block_dims]
    name = torch.cuda.get_device_name() if args.device.startswith("cuda") else platform.processor() or "cpu"
    print(f"# controller per 500 Hz tick vs physics substep, device={args.device} ({name}), ms, median")
    print(" | ".join(cols))
    for r in rows:
        cells = [f"{r[c]:.4f}" if isinstance(r.get(c), float) else str(r.get(c, "-")) for c in cols]
        print(" | ".join(cells))
        if "torch_compile_error" in r:
            print(f"  torch.compile failed at N={r['nworld']}: {r['torch_compile_error']}")
    if args.out:
        meta = {
            "device": args.device,
            "device_name": name,
            "torch": torch.__version__,
            "warp": wp.__version__,
            "iters": args.iters,
            "warmup": args.warmup,
            "numpy": np.__version__,
        }
        with open(args.out, "w") as f:
            json.dump({"meta": meta, "rows": rows}, f, indent=2)


if __name__ == "__main__":
    main()
