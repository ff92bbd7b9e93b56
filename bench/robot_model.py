"""Benchmark + accuracy report of the deploy-side kinematic robot model (control/robot_model.py).

Timings (median of ``--iters`` calls after ``--warmup``, perf_counter; on cuda with a synchronize
per call), per dtype and batch size:

* ``compute``: ``KinematicRobotModel.compute`` (torch, batched; all terms incl. Coriolis),
* ``compute_gravity_only``: the same with ``coriolis=False``,
* ``fk_only``: pytorch-kinematics' ``forward_kinematics_tensor`` alone (part of ``compute``),
* ``controller_inputs_np`` (B = 1): numpy in / numpy out, the call a deploy loop makes per tick,
* ``mujoco_forward+controller_inputs_mjc`` (B = 1, float64): the MuJoCo C path that needs MjData
  (``mj_forward`` + ``control.controller_inputs_mjc``), for scale.

Accuracy (``--accuracy``): every built-in clip (every ``--stride``-th frame) against MuJoCo C:
max errors of J, CoM, gravity H (relative), full H (relative), and the size of the velocity-product
(Coriolis/centrifugal) part of ``qfrc_bias`` on the actuated joints, with the error a gravity-only
H would make.

    python bench/robot_model.py --out docs/perf/robot_model_<date>_cpu.json
    python bench/robot_model.py --device cuda --batch 1 1024 16384 --no-accuracy --out gpu.json
"""

from __future__ import annotations

import argparse
import datetime
import importlib.metadata as md
import json
import os
import platform
import statistics
import time
from collections.abc import Callable

import mujoco
import numpy as np
import torch

from hybridmimic_rl.control import controller_inputs_mjc
from hybridmimic_rl.control.robot_model import KinematicRobotModel, state_from_qpos_qvel
from hybridmimic_rl.motion.library import BUILTIN_MOTIONS, load_motion
from robots.t1.constants import FOOT_SITES, NUM_JOINTS, T1_XML

DTYPES = {"float32": torch.float32, "float64": torch.float64}


def timeit(fn: Callable[[], object], iters: int, warmup: int, cuda: bool) -> dict[str, float]:
    """Median / p10 / p90 of ``fn()`` wall time in ms, and the smallest median of 5 consecutive
    blocks (``best_block_median_ms``: the least disturbed estimate on a shared CPU)."""
    for _ in range(warmup):
        fn()
    ts = []
    for _ in range(iters):
        t0 = time.perf_counter()
        fn()
        if cuda:
            torch.cuda.synchronize()
        ts.append(1e3 * (time.perf_counter() - t0))
    q = statistics.quantiles(ts, n=10)
    k = len(ts) // 5
    chunks = [ts[i * k : (i + 1) * k] for i in range(5)] if k >= 10 else [ts]
    return {"median_ms": statistics.median(ts), "p10_ms": q[0], "p90_ms": q[-1],
            "best_block_median_ms": min(statistics.median(c) for c in chunks), "iters": iters}  # fmt: skip


def random_state(m: mujoco.MjModel, B: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    qpos, qvel = np.zeros((B, m.nq)), rng.normal(0.0, 1.0, (B, m.nv))
    quat = rng.normal(size=(B, 4))
    qpos[:, 2] = 0.7
    qpos[:, 3:7] = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    qpos[:, 7:] = rng.uniform(m.jnt_range[1:, 0], m.jnt_range[1:, 1], (B, NUM_JOINTS))
    return qpos, qvel


def cases(km: KinematicRobotModel, st: dict, one: dict | None) -> dict[str, Callable[[], object]]:
    """The timed calls (``one``: the single-robot numpy state, B = 1 only)."""
    q_pk = st["q_joint"][:, km._perm]

    def fk_only() -> None:
        with torch.inference_mode():
            km.chain.forward_kinematics_tensor(q_pk)

    out = {
        "compute": lambda: km.compute(**st),
        "compute_gravity_only": lambda: km.compute(**st, coriolis=False),
        "fk_only": fk_only,
    }
    if one is not None:
        out["controller_inputs_np"] = lambda: km.controller_inputs(**one)
    return out


def timings(args, m: mujoco.MjModel) -> list[dict]:
    rows, cuda = [], args.device.startswith("cuda")
    models = {k: KinematicRobotModel(dtype=DTYPES[k], device=args.device) for k in args.dtypes}
    for threads in args.threads:
        torch.set_num_threads(threads)
        for dname, km in models.items():
            for B in args.batch:
                qpos, qvel = random_state(m, B)
                st = {k: torch.as_tensor(v, dtype=km.dtype, device=km.device)
                      for k, v in state_from_qpos_qvel(qpos, qvel).items()}  # fmt: skip
                iters = args.iters if B <= 64 else max(args.iters // 20, 10)
                one = state_from_qpos_qvel(qpos[0], qvel[0]) if B == 1 else None
                for name, fn in cases(km, st, one).items():
                    r = timeit(fn, iters, args.warmup, cuda)
                    rows.append({"case": name, "dtype": dname, "batch": B, "threads": threads, **r,
                                 "per_robot_us": 1e3 * r["median_ms"] / B})  # fmt: skip
                    print(f"{name:22s} {dname} B={B:5d} threads={threads}  median {r['median_ms']:7.3f} ms "
                          f"(p10 {r['p10_ms']:.3f}, p90 {r['p90_ms']:.3f}, best block "
                          f"{r['best_block_median_ms']:.3f})")  # fmt: skip
    d = mujoco.MjData(m)
    qpos, qvel = random_state(m, 1)
    d.qpos[:], d.qvel[:] = qpos[0], qvel[0]

    def mj_path() -> None:
        mujoco.mj_forward(m, d)
        controller_inputs_mjc(m, d)

    r = timeit(mj_path, args.iters, args.warmup, False)
    rows.append({"case": "mujoco_forward+controller_inputs_mjc", "dtype": "float64", "batch": 1, **r,
                 "per_robot_us": 1e3 * r["median_ms"]})  # fmt: skip
    print(f"{'mujoco reference path':24s} float64 B=     1  median {r['median_ms']:8.3f} ms")
    return rows


def clip_states(name: str, stride: int) -> tuple[np.ndarray, np.ndarray]:
    c = load_motion(name)
    idx = np.arange(0, c.num_frames, stride)
    R = np.zeros((len(idx), 9))
    for i, t in enumerate(idx):
        mujoco.mju_quat2Mat(R[i], c.body_quat_w[t, 0])
    w_b = np.einsum("nji,nj->ni", R.reshape(-1, 3, 3), c.body_ang_vel_w[idx, 0])
    qpos = np.concatenate([c.body_pos_w[idx, 0], c.body_quat_w[idx, 0], c.joint_pos[idx]], 1)
    return qpos, np.concatenate([c.body_lin_vel_w[idx, 0], w_b, c.joint_vel[idx]], 1)


def accuracy(args, m: mujoco.MjModel) -> list[dict]:
    d, rows = mujoco.MjData(m), []
    sites = [m.site(s).id for s in FOOT_SITES]
    models = {k: KinematicRobotModel(dtype=DTYPES[k]) for k in args.dtypes}
    for clip in BUILTIN_MOTIONS:
        qpos, qvel = clip_states(clip, args.stride)
        n = len(qpos)
        J, com, H, G = np.zeros((n, 2, 6, m.nv)), np.zeros((n, 3)), np.zeros((n, m.nv)), np.zeros((n, m.nv))
        for i in range(n):
            d.qpos[:], d.qvel[:] = qpos[i], qvel[i]
            mujoco.mj_forward(m, d)
            for k, s in enumerate(sites):
                mujoco.mj_jacSite(m, d, J[i, k, :3], J[i, k, 3:], s)
            com[i], H[i] = d.subtree_com[1], d.qfrc_bias
            d.qvel[:] = 0.0
            mujoco.mj_forward(m, d)
            G[i] = d.qfrc_bias
        cor = (H - G)[:, 6:]
        row = {
            "clip": clip, "states": n,
            "coriolis_act_max_Nm": float(np.abs(cor).max()),
            "coriolis_act_rms_Nm": float(np.sqrt((cor**2).mean())),
            "gravity_act_max_Nm": float(np.abs(G[:, 6:]).max()),
            "coriolis_over_gravity_act": float(np.linalg.norm(cor) / np.linalg.norm(G[:, 6:])),
        }  # fmt: skip
        st = state_from_qpos_qvel(qpos, qvel)
        for dname, km in models.items():
            t = km.compute(**st)
            g = km.compute(**st, coriolis=False).qfrc_bias.double().numpy()
            h = t.qfrc_bias.double().numpy()
            row[dname] = {
                "J_max_err": float(np.abs(t.foot_jac.double().numpy() - J).max()),
                "com_max_err_m": float(np.abs(t.com_pos.double().numpy() - com).max()),
                "gravity_rel_err": float((np.abs(g - G).max(1) / np.abs(G).max(1)).max()),
                "H_rel_err": float((np.abs(h - H).max(1) / np.abs(H).max(1)).max()),
                "H_max_err_Nm": float(np.abs(h - H).max()),
                "gravity_only_H_max_err_Nm": float(np.abs(g - H).max()),
            }
        rows.append(row)
        print(f"{clip:14s} n={n:4d} Coriolis(act) max {row['coriolis_act_max_Nm']:7.2f} N·m, rms "
              f"{row['coriolis_act_rms_Nm']:.3f}; " + "; ".join(
                  f"{k}: J {v['J_max_err']:.1e} com {v['com_max_err_m']:.1e} g {v['gravity_rel_err']:.1e} "
                  f"H {v['H_rel_err']:.1e}" for k, v in row.items() if k in DTYPES))  # fmt: skip
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--batch", type=int, nargs="+", default=[1, 1024])
    ap.add_argument("--dtypes", nargs="+", default=["float32", "float64"], choices=sorted(DTYPES))
    ap.add_argument("--iters", type=int, default=2000)
    ap.add_argument("--warmup", type=int, default=100)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, torch.get_num_threads()],
                    help="torch.set_num_threads values to time (default: 1 and torch's default)")
    ap.add_argument("--stride", type=int, default=2, help="clip frame stride of the accuracy report")
    ap.add_argument("--no-accuracy", dest="accuracy", action="store_false")
    ap.add_argument("--out", default=None, help="write the JSON report here")
    args = ap.parse_args()
    args.threads = sorted(set(args.threads))
    m = mujoco.MjModel.from_xml_path(str(T1_XML))
    dev = torch.cuda.get_device_name() if args.device.startswith("cuda") else f"CPU ({os.cpu_count()} cores)"
    report = {
        "date": datetime.date.today().isoformat(),
        "device": dev,
        "host": platform.node(),
        "cpu": platform.processor() or platform.machine(),
        "torch_default_threads": torch.get_num_threads(),
        "loadavg_at_start": list(os.getloadavg()),
        "versions": {p: md.version(p) for p in ("torch", "pytorch-kinematics", "mujoco", "numpy")},
        "command": "python bench/robot_model.py " + " ".join(
            f"--{k.replace('_', '-')} {' '.join(map(str, v)) if isinstance(v, list) else v}"
            for k, v in vars(args).items() if v is not None and k not in ("accuracy", "out")
        ) + ("" if args.accuracy else " --no-accuracy"),  # fmt: skip
        "timings": timings(args, m),
        "accuracy": accuracy(args, m) if args.accuracy else [],
    }
    report["loadavg_at_end"] = list(os.getloadavg())
    if args.out:
        with open(args.out, "w") as f:
            json.dump(report, f, indent=1)
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
