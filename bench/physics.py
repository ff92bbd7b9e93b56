"""Physics throughput of the sim backends: physics steps/s for a standing and a PD-driven robot.

    python bench/physics.py --backend warp mjc --device cpu --nworld 1 8 --steps 20 --out perf.json

One timed call = ``backend.step(10)`` (on warp+cuda: one CUDA graph of 10 substeps, the PD hook
included); the first calls (compilation, graph capture) are warm-up and never timed.  Reported:
median seconds per call over ``--steps`` calls and physics steps/s = nworld * 10 / median.
Scenarios: ``stand`` (PD to the home pose: the robot stands still) and
``move`` (PD to the home pose plus a 1 Hz sinusoid on every joint, so the robot moves).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time

import numpy as np
import torch

from hybridmimic_rl.sim import make_backend
from robots.t1 import constants as C

NSUB = 10


class PDHook:
    """u = K_P (q_cmd - q) - K_D qd (paper eq. 6) with q_cmd = home + amp * sin(2 pi f t) per joint."""

    def __init__(self, backend, amp: float):
        dev, f32 = backend.device, torch.float32
        self.kp = torch.tensor(C.KP_BEYONDMIMIC, dtype=f32, device=dev)
        self.kd = torch.tensor(C.KD_BEYONDMIMIC, dtype=f32, device=dev)
        self.q0 = torch.tensor(C.DEFAULT_JOINT_POS, dtype=f32, device=dev)
        self.phase = torch.linspace(0.0, math.pi, C.NUM_JOINTS, device=dev)
        self.amp = amp
        n = (backend.nworld, C.NUM_JOINTS)
        self.buf, self.tmp = torch.zeros(n, device=dev), torch.zeros(n, device=dev)

    def __call__(self, b) -> None:  # in-place ops only: graph-capturable, no allocation
        self.buf.copy_(b.time[:, None].expand_as(self.buf)).mul_(2.0 * math.pi)
        self.buf.add_(self.phase).sin_().mul_(self.amp).add_(self.q0).sub_(b.qpos[:, 7:]).mul_(self.kp)
        torch.mul(b.qvel[:, 6:], self.kd, out=self.tmp)
        torch.sub(self.buf, self.tmp, out=b.ctrl)


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def bench_one(backend_name: str, device: str, nworld: int, scenario: str, steps: int, warmup: int) -> dict:
    b = make_backend(backend_name, nworld, device=device)
    q = torch.tensor(np.tile(C.DEFAULT_QPOS, (nworld, 1)))
    b.reset(torch.arange(nworld), q, torch.zeros(nworld, C.NUM_DOF))
    b.set_substep_hook(PDHook(b, amp=0.0 if scenario == "stand" else 0.3))
    for _ in range(warmup):
        b.step(NSUB)
    _sync(b.device)
    times = []
    for _ in range(steps):
        t0 = time.perf_counter()
        b.step(NSUB)
        _sync(b.device)
        times.append(time.perf_counter() - t0)
    bad = b.check()  # raises SimOverflowError on buffer overflow
    med = statistics.median(times)
    return {
        "backend": backend_name, "device": device, "nworld": nworld, "scenario": scenario,
        "substeps_per_call": NSUB, "median_s_per_call": med, "physics_steps_per_s": nworld * NSUB / med,
        "fallen_or_bad_worlds": int(len(bad)) + int((b.qpos[:, 2] < 0.4).sum().item()),
    }


def main(argv=None) -> list[dict]:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--backend", nargs="+", default=["warp", "mjc"], choices=["warp", "mjc"])
    p.add_argument("--device", default="cpu")
    p.add_argument("--nworld", nargs="+", type=int, default=[1, 4, 16])
    p.add_argument("--steps", type=int, default=20, help="timed calls of step(10)")
    p.add_argument("--warmup", type=int, default=3, help="untimed calls first (compile, capture)")
    p.add_argument("--scenario", nargs="+", default=["stand", "move"], choices=["stand", "move"])
    p.add_argument("--out", default=None, help="write the rows as JSON here")
    a = p.parse_args(argv)
    rows = []
    head = ("backend", "device", "nworld", "scenario", "ms/call(10)", "steps/s", "bad")
    print("{:8} {:7} {:>7} {:8} {:>12} {:>12} {:>4}".format(*head))
    for be in a.backend:
        for n in a.nworld:
            for sc in a.scenario:
                r = bench_one(be, a.device, n, sc, a.steps, a.warmup)
                rows.append(r)
                print(f"{be:8} {a.device:7} {n:7d} {sc:8} {1e3 * r['median_s_per_call']:12.2f} "
                      f"{r['physics_steps_per_s']:12,.0f} {r['fallen_or_bad_worlds']:4d}", flush=True)
    if a.out:
        with open(a.out, "w") as f:
            json.dump(rows, f, indent=2)
    return rows


if __name__ == "__main__":
    main()
