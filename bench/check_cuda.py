"""GPU correctness check (not a benchmark): the captured CUDA graph replays exactly what the
eager substep loop computes, and the fused Warp controller kernel agrees with the torch
controller inside the real environment.

Three MimicEnvs of the same Hybrid task, same seed, zero actions, no randomisation:
  A  warp + cuda, fused kernel, CUDA graph      (the training path)
  B  warp + cuda, fused kernel, eager substeps  (same maths, no graph)
  C  warp + cuda, torch controller, eager       (independent controller implementation)
Prints max |A-B| and |A-C| of qpos, F* and u_FF after each block of policy steps.

    python bench/check_cuda.py --num-envs 256 --steps 50
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import torch  # noqa: E402

import tasks  # noqa: E402


def make(task: str, n: int, graph: bool, kernel: str, device: str):
    return tasks.make(task, num_envs=n, device=device, backend="warp", **{
        "backend_cfg": {"graph": graph}, "controller.kernel": kernel,
        "events.enabled": False, "terminations.enabled": False})


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", default="T1-Walk-Hybrid-Play")
    p.add_argument("--num-envs", type=int, default=256)
    p.add_argument("--steps", type=int, default=50)
    p.add_argument("--device", default="cuda", help="cpu runs B and C only meaningfully (no graph on cpu)")
    a = p.parse_args()
    envs = {"A": make(a.task, a.num_envs, True, "warp", a.device),
            "B": make(a.task, a.num_envs, False, "warp", a.device),
            "C": make(a.task, a.num_envs, False, "torch", a.device)}
    act = torch.zeros(a.num_envs, envs["A"].num_actions, device=a.device)
    worst = {"AB": 0.0, "AC": 0.0}
    for t in range(1, a.steps + 1):
        for e in envs.values():
            e.step(act)
        if t % 10 == 0:
            A, B, C = (envs[k] for k in "ABC")
            row = []
            for name, (x, y) in {"AB": (A, B), "AC": (A, C)}.items():
                dq = (x.sim.qpos - y.sim.qpos).abs().max().item()
                dF = (x.controller.F_star - y.controller.F_star).abs().max().item()
                du = (x.controller.u_ff - y.controller.u_ff).abs().max().item()
                worst[name] = max(worst[name], dq)
                row.append(f"{name}: qpos {dq:.2e} F* {dF:.2e} u_FF {du:.2e}")
            finite = all(torch.isfinite(e.sim.qpos).all().item() for e in envs.values())
            print(f"step {t:4d} | " + " | ".join(row) + f" | finite {finite}")
    print(f"max qpos diff graph vs eager: {worst['AB']:.3e}; fused kernel vs torch: {worst['AC']:.3e}")


if __name__ == "__main__":
    main()
