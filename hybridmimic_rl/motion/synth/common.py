"""Shared pieces of the clip builders: the standing pose, step sequences, ZMP references."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import mujoco
import numpy as np

from hybridmimic_rl.motion.synth.com import PreviewWeights, zmp_preview_batch
from hybridmimic_rl.motion.synth.swing import LEFT, RIGHT, FootPose, FootTracks, Swing, left_load
from robots.t1.constants import DEFAULT_QPOS, T1_XML

FPS = 50.0


@dataclass(frozen=True)
class Stance:
    """Standing pose facts from ``DEFAULT_QPOS``: sole xy, CoM, CoM offset from the feet midpoint."""

    left: FootPose
    right: FootPose
    com: np.ndarray  # (3,)
    zmp_offset: float  # CoM x minus sole-site x (the ZMP point of a foot, foot frame)

    @property
    def width(self) -> float:
        return self.left.y - self.right.y


@lru_cache(maxsize=1)
def standing() -> Stance:
    model = mujoco.MjModel.from_xml_path(str(T1_XML))
    data = mujoco.MjData(model)
    data.qpos[:] = DEFAULT_QPOS
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    ls, rs = data.site("left_sole").xpos, data.site("right_sole").xpos
    com = data.subtree_com[1].copy()
    # feet symmetric about y = 0 (the model is symmetric to 1e-6)
    y = 0.5 * (ls[1] - rs[1])
    x = 0.5 * (ls[0] + rs[0])
    return Stance(FootPose(x, y), FootPose(x, -y), np.array([com[0], 0.0, com[2]]), float(com[0] - x))


def time_grid(duration: float, fps: float = FPS) -> np.ndarray:
    n = int(round(duration * fps))
    return np.arange(n) / fps


def progress_steps(
    start: tuple[FootPose, FootPose],
    first: int,
    direction: np.ndarray,
    half_step: float,
    n_progress: int,
    t_first: float,
    period: float,
    swing: float,
    height: float = 0.06,
) -> list[Swing]:
    """Walking steps along ``direction``: swing ``k`` (1-based, alternating feet from ``first``)
    puts its foot ``k * half_step`` ahead of its start line; a final swing brings the trailing
    foot level (``n_progress`` progress swings + 1 joining swing)."""
    d = np.asarray(direction, dtype=np.float64)
    swings = []
    foot = first
    for k in range(1, n_progress + 2):
        adv = min(k, n_progress) * half_step
        base = start[foot]
        end = FootPose(base.x + adv * d[0], base.y + adv * d[1], base.yaw)
        t0 = t_first + (k - 1) * period
        swings.append(Swing(foot, t0, t0 + swing, end, height))
        foot = RIGHT if foot == LEFT else LEFT
    return swings


ZMP_INWARD = 0.02  # m, single-support ZMP point moved this far towards the other foot


def foot_zmp_points(feet: FootTracks, offset: float) -> np.ndarray:
    """Per-foot ZMP reference point ``(T,2,2)``: the sole site moved ``offset`` along the foot and
    ``ZMP_INWARD`` across it towards the other foot (less lateral sway, 3 cm from the inner edge)."""
    yaw = feet.yaw
    fwd = np.stack([np.cos(yaw), np.sin(yaw)], axis=-1)
    left = np.stack([-np.sin(yaw), np.cos(yaw)], axis=-1)
    inward = np.array([-1.0, 1.0])[None, :, None] * left  # left foot: towards -y_foot
    return feet.pos[..., :2] + offset * fwd + ZMP_INWARD * inward


def zmp_reference(feet: FootTracks, t: np.ndarray, offset: float) -> np.ndarray:
    """ZMP reference ``(T,2)``: load-shared between the feet (:func:`left_load`), NaN in flight."""
    lam = left_load(feet.contact, t)
    pts = foot_zmp_points(feet, offset)
    return lam[:, None] * pts[:, 0] + (1.0 - lam[:, None]) * pts[:, 1]


def preview_com(
    feet: FootTracks, t: np.ndarray, z: np.ndarray, weights: PreviewWeights | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """CoM ``(T,3)`` by batch ZMP preview on the feet plan, plus the ZMP reference ``(T,2)``."""
    st = standing()
    p_ref = zmp_reference(feet, t, st.zmp_offset)
    dt = float(t[1] - t[0])
    c_start = p_ref[0] if np.all(np.isfinite(p_ref[0])) else feet.pos[0, :, :2].mean(0)
    c_end = p_ref[-1] if np.all(np.isfinite(p_ref[-1])) else feet.pos[-1, :, :2].mean(0)
    cxy = zmp_preview_batch(p_ref, z, dt, c_start, c_end, weights)
    return np.column_stack([cxy, z]), p_ref


def arm_swing_posture(feet: FootTracks, yaw: np.ndarray, gain: float = 1.2) -> np.ndarray:
    """Posture targets ``(T, nq)`` with shoulder pitch swinging opposite to the same-side foot.

    Uses the fore-aft offset of each foot from the feet midpoint in the heading frame.
    """
    from robots.t1.constants import JOINT_NAMES

    T = feet.pos.shape[0]
    q = np.tile(DEFAULT_QPOS, (T, 1))
    mid = feet.pos[:, :, :2].mean(axis=1)
    fwd = np.stack([np.cos(yaw), np.sin(yaw)], axis=-1)
    for foot, side in ((LEFT, "Left"), (RIGHT, "Right")):
        ahead = np.einsum("ti,ti->t", feet.pos[:, foot, :2] - mid, fwd)
        q[:, 7 + JOINT_NAMES.index(f"{side}_Shoulder_Pitch")] = np.clip(gain * ahead, -0.6, 0.6)
    return q
