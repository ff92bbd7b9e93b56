"""The ``glitch`` gate: the robot's root position, root rotation or a sole site jumps within one
frame (:mod:`hybridmimic_rl.motion.glitch` says how a jump is told from fast motion)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from hybridmimic_rl.motion.glitch import Glitch, pose_glitches

from .kin import GateResult, Kinematics


def clip_glitches(qpos: np.ndarray, kin: Kinematics, fps: float) -> list[Glitch]:
    """Jumps of the root (``qpos`` position and wxyz quaternion) and of the two sole sites."""
    R = Rotation.from_quat(qpos[:, [4, 5, 6, 3]]).as_matrix()
    return pose_glitches(fps, qpos[:, :3], R, {"left sole": kin.sole[:, 0], "right sole": kin.sole[:, 1]})


def glitch_frames(glitches: list[Glitch], T: int) -> np.ndarray:
    """``(T,)`` True on both frames of every jump."""
    out = np.zeros(T, dtype=bool)
    for g in glitches:
        out[g.frame : g.frame + 2] = True
    return out


def gate_glitch(glitches: list[Glitch]) -> GateResult:
    """Passes when nothing jumps; the value is the largest jump over its limit."""
    worst = max((g.size / g.limit for g in glitches), default=0.0)
    more = f" (+{len(glitches) - 4} more)" if len(glitches) > 4 else ""
    detail = "; ".join(g.describe() for g in glitches[:4]) + more
    return GateResult("glitch", not glitches, float(worst), 1.0, detail or "jump / limit")
