"""Regenerate the built-in reference clips into data/motions/ (synthesis + whole-body IK).

    python scripts/make_motions.py [--only NAME ...] [--out DIR]

Prints each clip's quality-gate results (hybridmimic_rl/motion/quality.py); exits non-zero if a
gate fails (the file is still written, so it can be inspected).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from hybridmimic_rl.motion.clip import clip_from_trajectory, save_clip
from hybridmimic_rl.motion.library import BUILTIN_DURATIONS, MOTION_DIR
from hybridmimic_rl.motion.quality import run_gates
from hybridmimic_rl.motion.synth.build import BUILDERS, JOINT_SPACE, synthesize
from robots.t1.constants import JOINT_NAMES

ARRAY_FIELDS = ("joint_pos", "joint_vel", "body_pos_w", "body_quat_w", "body_lin_vel_w", "body_ang_vel_w")


def make_one(name: str, out_dir: Path) -> bool:
    t0 = time.perf_counter()
    if name in JOINT_SPACE:
        root_pos, root_quat, joint_pos, fps = JOINT_SPACE[name]()
        meta = {"name": name, "made_by": "scripts/make_motions.py"}
    else:
        traj = synthesize(name)
        root_pos, root_quat, joint_pos, fps = traj.root_pos, traj.root_quat, traj.joint_pos, traj.fps
        meta = {**traj.plan.meta, "name": name, "ik_max_foot_err_m": traj.max_foot_err,
                "ik_max_com_err_m": traj.max_com_err, "made_by": "scripts/make_motions.py"}
    clip = clip_from_trajectory(root_pos, root_quat, joint_pos, fps, JOINT_NAMES, meta)
    path = save_clip(clip, out_dir / f"{name}.npz", precision="float32")
    qpos = np.concatenate([root_pos, root_quat, joint_pos], axis=1)
    gates = run_gates(qpos, fps, clip.contact, duration=BUILTIN_DURATIONS[name], zmp=True, speed=True)
    dt = time.perf_counter() - t0
    size_kb = path.stat().st_size / 1024
    print(f"{name}: {clip.joint_pos.shape[0]} frames, {size_kb:.0f} kB, {dt:.1f} s -> {path}")
    for g in gates:
        print(f"    {g}")
    return all(g.passed for g in gates)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="+", choices=[*BUILDERS, *JOINT_SPACE], help="clips (default: all)")
    ap.add_argument("--out", type=Path, default=MOTION_DIR, help=f"output folder (default {MOTION_DIR})")
    args = ap.parse_args(argv)
    names = args.only or [*BUILDERS, *JOINT_SPACE]
    ok = True
    for name in names:
        ok &= make_one(name, args.out)
    print("all gates passed" if ok else "SOME GATES FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
