"""GPU correctness check (not a benchmark): the captured CUDA graphs replay what eager stepping
computes, and the fused Warp controller kernel agrees with the torch controller in the real env.

Part 1, zero actions, no randomisation, no terminations (Hybrid task, same seed):
  A  warp + cuda, fused kernel, whole-step CUDA graph   (the training path)
  B  warp + cuda, fused kernel, eager step and substeps (same maths, no graph)
  C  warp + cuda, torch controller, eager               (independent controller implementation)
  max |A-B| and |A-C| of qpos, F* and u_FF every 10 policy steps.

Part 2, the training configuration (randomisation, pushes, terminations, resets, adaptive
sampling) with random actions, same seed:
  G  whole-step CUDA graph      E  eager step (the substeps still one Warp graph)
  per block of steps: max |obs| / |reward| difference, dones that disagree, dones so far. The RNG
  draws are the same in both (Philox offsets), so the runs agree until float non-associativity of
  the solver's atomics lets chaotic contact dynamics drift apart.

    python bench/check_cuda.py --num-envs 256 --steps 50
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import torch  # noqa: E402

import tasks  # noqa: E402


def make(task: str, n: int, device: str, *, step_graph: bool, substep_graph: bool, kernel: str = "warp",
         train_cfg: bool = False):  # fmt: skip
    kw = {"backend_cfg": {"graph": substep_graph}, "cuda_graph": step_graph, "controller.kernel": kernel}
    if not train_cfg:
        kw.update({"events.enabled": False, "terminations.enabled": False})
    return tasks.make(task, num_envs=n, device=device, backend="warp", **kw)


def part1(a) -> float:
    play, n, dev = a.task + "-Play", a.num_envs, a.device
    envs = {"A": make(play, n, dev, step_graph=True, substep_graph=True),
            "B": make(play, n, dev, step_graph=False, substep_graph=False),
            "C": make(play, n, dev, step_graph=False, substep_graph=False, kernel="torch")}  # fmt: skip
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
                dF = (x.F_star - y.F_star).abs().max().item()
                du = (x.u_ff - y.u_ff).abs().max().item()
                worst[name] = max(worst[name], dq)
                row.append(f"{name}: qpos {dq:.2e} F* {dF:.2e} u_FF {du:.2e}")
            finite = all(torch.isfinite(e.sim.qpos).all().item() for e in envs.values())
            print(f"step {t:4d} | " + " | ".join(row) + f" | finite {finite}")
    print(f"part 1: max qpos diff graph vs eager: {worst['AB']:.3e}; "
          f"fused kernel vs torch: {worst['AC']:.3e}")  # fmt: skip
    return worst["AB"]


def part2(a) -> None:
    G = make(a.task, a.num_envs, a.device, step_graph=True, substep_graph=True, train_cfg=True)
    E = make(a.task, a.num_envs, a.device, step_graph=False, substep_graph=True, train_cfg=True)
    gen = torch.Generator(device=a.device).manual_seed(1)
    done_total = 0
    first_drift = None
    for t in range(1, a.steps + 1):
        act = 0.3 * torch.randn(a.num_envs, G.num_actions, device=a.device, generator=gen)
        og, rg, dg, xg = G.step(act)
        oe, re_, de, xe = E.step(act)
        d_obs = max((og[k] - oe[k]).abs().max().item() for k in ("policy", "critic"))
        d_rew = (rg - re_).abs().max().item()
        d_done = int((dg != de).sum())
        done_total += int(dg.sum())
        if first_drift is None and (d_obs > 1e-3 or d_done):
            first_drift = t
        if t % 5 == 0 or t <= 3:
            print(f"step {t:4d} | max |obs| diff {d_obs:.2e} | |reward| diff {d_rew:.2e} | "
                  f"dones differ {d_done:4d} | dones so far (graph) {done_total}")  # fmt: skip
    lg = {k: float(v) for k, v in xg["log"].items() if k.startswith("Reward/")}
    le = {k: float(v) for k, v in xe["log"].items() if k.startswith("Reward/")}
    worst = max(abs(lg[k] - le[k]) for k in lg)
    print(f"part 2: first step with obs diff > 1e-3 or a differing done: {first_drift}; "
          f"{done_total} resets in the graph env; last-step reward-term means differ by <= {worst:.2e}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", default="T1-Walk-Hybrid", help="training task id (part 1 uses its -Play)")
    p.add_argument("--num-envs", type=int, default=256)
    p.add_argument("--steps", type=int, default=50)
    p.add_argument("--device", default="cuda")
    p.add_argument("--parts", nargs="+", type=int, default=[1, 2])
    a = p.parse_args()
    if 1 in a.parts:
        part1(a)
    if 2 in a.parts:
        part2(a)


if __name__ == "__main__":
    main()
