"""Resampling of a trajectory to the policy rate (50 Hz by default).

Positions and joint angles are interpolated linearly, the root orientation by slerp.  Velocities
are not interpolated: :func:`resample_clip` rebuilds the clip with
:func:`~hybridmimic_rl.motion.clip.clip_from_trajectory`, so they are finite differences of the
resampled positions (consistent with what the policy sees frame to frame).
"""

from __future__ import annotations

import numpy as np

from hybridmimic_rl.math.quat_np import quat_conj, quat_exp, quat_log, quat_mul
from robots.t1.constants import JOINT_NAMES

from .clip import MotionClip, MotionFormatError, clip_from_trajectory, normalize_root_quats

POLICY_FPS = 50.0
MIN_RATE = 1.0  # Hz: the slowest frame rate a clip or a command-line rate may have
MAX_RATE = 1000.0  # Hz: the fastest (mocap is 60-480 Hz; above this a rate is a typo or a unit error)
MAX_FRAMES = 100_000  # longest clip a resample may produce (33 min at 50 Hz, ~250 MB of FK arrays)


def check_rate(value: object, what: str) -> float:
    """``value`` as a float frame rate within ``[MIN_RATE, MAX_RATE]``, else :class:`MotionFormatError`
    naming ``what``. Command lines and readers call it before anything is read or allocated."""
    try:
        f = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise MotionFormatError(f"{what} must be a number, got {value!r}") from None
    if not (MIN_RATE <= f <= MAX_RATE):  # also False for NaN
        raise MotionFormatError(
            f"{what} must be a frame rate between {MIN_RATE:g} and {MAX_RATE:g} Hz, got {value}"
        )
    return f


def check_frame_count(duration: float, fps_out: float, what: str) -> int:
    """Frames ``floor(duration * fps_out) + 1`` of a resample, checked against ``MAX_FRAMES``
    before any array is allocated (a wrong rate would otherwise exhaust memory)."""
    n = duration * fps_out
    if not np.isfinite(n) or n + 1 > MAX_FRAMES:
        raise MotionFormatError(
            f"{what}: {duration:.6g} s at {fps_out:.6g} Hz would be {n + 1:.3g} frames, more than "
            f"the {MAX_FRAMES} allowed (is a frame rate wrong?)"
        )
    return int(np.floor(n + 1e-9)) + 1


def continuous_quats(q: np.ndarray) -> np.ndarray:
    """Flip signs so that consecutive quaternions ``(T, 4)`` lie in the same hemisphere."""
    q = np.array(q, dtype=np.float64)
    for t in range(1, q.shape[0]):
        if np.dot(q[t], q[t - 1]) < 0.0:
            q[t] = -q[t]
    return q


def slerp(q0: np.ndarray, q1: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """Spherical interpolation ``(..., 4)`` wxyz, shortest arc: ``exp(alpha log(q1 q0^*)) q0``."""
    d = quat_mul(q1, quat_conj(q0))
    return quat_mul(quat_exp(alpha[..., None] * quat_log(d)), q0)


def sample_times(num_frames: int, fps_in: float, fps_out: float) -> np.ndarray:
    """Output times ``k / fps_out`` covering ``[0, (T-1)/fps_in]`` (the last one not after the end)."""
    duration = (num_frames - 1) / fps_in
    n = check_frame_count(duration, fps_out, "resample")
    return np.arange(n) / fps_out


def resample_trajectory(
    root_pos: np.ndarray,
    root_quat_wxyz: np.ndarray,
    joint_pos: np.ndarray,
    fps_in: float,
    fps_out: float = POLICY_FPS,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(root_pos, root_quat_wxyz, joint_pos)`` at ``fps_out``: linear / slerp / linear."""
    for name, f in (("fps_in", fps_in), ("fps_out", fps_out)):
        if not np.isfinite(f) or f <= 0.0:
            raise MotionFormatError(f"resample_trajectory: {name} must be > 0, got {f}")
    T = joint_pos.shape[0]
    if T < 2 or root_pos.shape != (T, 3) or root_quat_wxyz.shape != (T, 4):
        raise MotionFormatError(
            f"resample_trajectory: need T >= 2 and matching shapes, got root_pos {root_pos.shape}, "
            f"root_quat {root_quat_wxyz.shape}, joint_pos {joint_pos.shape}"
        )
    t_out = sample_times(T, fps_in, fps_out)
    s = t_out * fps_in  # fractional input index
    i0 = np.minimum(np.floor(s + 1e-9).astype(np.int64), T - 2)
    alpha = np.clip(s - i0, 0.0, 1.0)
    a = alpha[:, None]
    pos = (1.0 - a) * root_pos[i0] + a * root_pos[i0 + 1]
    jp = (1.0 - a) * joint_pos[i0] + a * joint_pos[i0 + 1]
    q = continuous_quats(normalize_root_quats(root_quat_wxyz, "resample_trajectory"))
    quat = slerp(q[i0], q[i0 + 1], alpha)
    return pos, quat / np.linalg.norm(quat, axis=1, keepdims=True), jp


def resample_clip(clip: MotionClip, fps_out: float = POLICY_FPS, **contact_kw: float) -> MotionClip:
    """``clip`` at ``fps_out``, rebuilt (FK, finite-difference velocities, contact labels)."""
    pos, quat, jp = resample_trajectory(clip.root_pos_w, clip.root_quat_w, clip.joint_pos, clip.fps, fps_out)
    kw = {k: clip.meta[k] for k in ("contact_height", "contact_speed") if k in clip.meta}
    kw.update(contact_kw)
    meta = {k: v for k, v in clip.meta.items() if k not in kw}
    meta["resampled_from_fps"] = clip.fps
    return clip_from_trajectory(pos, quat, jp, fps_out, JOINT_NAMES, meta=meta, **kw)
