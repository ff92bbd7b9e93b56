"""Tracking glitches: a position or rotation that jumps within one frame (numpy only).

A marker swap or a re-registration of the capture's skeleton solver moves a joint (or the whole
skeleton, through its root) by centimetres between two frames, and either jumps back a few frames
later (a spike) or stays there (a step). Smooth motion never does: its frame-to-frame step changes
only by ``a dt^2``. So a step ``d_k = x_{k+1} - x_k`` is a **jump** when it differs from the median
of its neighbouring steps (``NEIGHBOURS`` on each side, itself left out) by more than

    limit(fps) = jump + accel / fps^2

``jump`` is a displacement no smooth motion makes within one frame at any rate, ``accel / fps^2``
the step change that real accelerations (foot impacts, a soccer kick) reach at that rate. The
values of :data:`ROOT_POSITION`, :data:`ROOT_ROTATION` and :data:`FOOT_POSITION` were set on the
eight CMU trials in ``../shared/mocap/cmu`` (120 fps), the two 60 fps excerpts in
``data/mocap/cmu`` and every library clip (50 fps), see docs/MOTIONS.md ("Tracking glitches").

:func:`repair_translation` / :func:`repair_rotation` rebuild a signal with each jump step replaced
by the neighbours' median step: a spike is removed, a step is removed by shifting what follows.
For positions this is exact; for rotations the steps kept inside a spike are world-frame steps of
the displaced frames, so the repair is off by about (spike angle) x (rotation within the spike),
0.4 deg for a 20 deg spike during a 1 deg yaw step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

NEIGHBOURS = 3  # steps on each side whose median predicts a step


@dataclass(frozen=True)
class JumpLimit:
    """Largest step change ``jump + accel / fps^2`` (m or rad) that is not a glitch."""

    jump: float
    accel: float

    def at(self, fps: float) -> float:
        return self.jump + self.accel / fps**2


ROOT_POSITION = JumpLimit(0.010, 60.0)  # m, m/s^2: 14 mm at 120 fps, 34 mm at 50 fps
ROOT_ROTATION = JumpLimit(np.deg2rad(6.0), np.deg2rad(8000.0))  # rad: 6.6 deg at 120 fps, 9.2 at 50
FOOT_POSITION = JumpLimit(0.025, 400.0)  # m: 53 mm at 120 fps, 185 mm at 50 fps (a sprinting swing: 166 mm)


@dataclass(frozen=True)
class Glitch:
    """One jump: the step from frame ``frame`` to ``frame + 1`` of signal ``what``."""

    what: str  # e.g. "root position", "root rotation", "left foot position"
    frame: int  # index of the frame before the jump (0-based, in the sequence checked)
    size: float  # step minus the neighbours' median step (m, or rad for a rotation)
    limit: float

    def describe(self, first_frame: int = 0, unit: str = "") -> str:
        """``root rotation jumps 17.7 deg between frames 678 and 679 (limit 6.6)``; frame numbers
        offset by ``first_frame``."""
        k = self.frame + first_frame
        if "rotation" in self.what:
            size, lim, u = np.rad2deg(self.size), np.rad2deg(self.limit), " deg"
        else:
            size, lim, u = 1000.0 * self.size, 1000.0 * self.limit, " mm"
        return f"{self.what} jumps {size:.1f}{u or unit} between frames {k} and {k + 1} (limit {lim:.1f}{u})"

    def as_dict(self, first_frame: int = 0) -> dict:
        """JSON-friendly record (frame numbers offset by ``first_frame``)."""
        return {"what": self.what, "frame": int(self.frame + first_frame), "size": float(self.size),
                "limit": float(self.limit)}


def excess_steps(steps: np.ndarray, neighbours: int = NEIGHBOURS) -> np.ndarray:
    """``(N,)`` norm of each step ``(N, D)`` minus the component-wise median of the ``neighbours``
    steps on each side of it (itself left out; fewer at the ends)."""
    steps = np.asarray(steps, dtype=np.float64)
    N = steps.shape[0]
    out = np.zeros(N)
    for k in range(N):
        idx = [j for j in range(k - neighbours, k + neighbours + 1) if j != k and 0 <= j < N]
        if idx:
            out[k] = np.linalg.norm(steps[k] - np.median(steps[idx], axis=0))
    return out


def rotation_steps(R: np.ndarray) -> np.ndarray:
    """``(T-1, 3)`` rotation vectors of ``R_{k+1} R_k^T`` (world-frame steps) of ``R (T, 3, 3)``."""
    return Rotation.from_matrix(np.einsum("tij,tkj->tik", R[1:], R[:-1])).as_rotvec()


def find_jumps(steps: np.ndarray, limit: float, what: str) -> list[Glitch]:
    """Every step of ``steps (N, D)`` whose excess (:func:`excess_steps`) is above ``limit``."""
    ex = excess_steps(steps)
    return [Glitch(what, int(k), float(ex[k]), float(limit)) for k in np.flatnonzero(ex > limit)]


def pose_glitches(fps: float, root_pos: np.ndarray, root_rot: np.ndarray,
                  feet: dict[str, np.ndarray]) -> list[Glitch]:
    """Jumps of a root trajectory (``(T,3)`` positions, ``(T,3,3)`` rotations) and of foot points
    ``name -> (T,3)`` at ``fps``, sorted by frame."""
    out = find_jumps(np.diff(root_pos, axis=0), ROOT_POSITION.at(fps), "root position")
    out += find_jumps(rotation_steps(root_rot), ROOT_ROTATION.at(fps), "root rotation")
    for name, x in feet.items():
        out += find_jumps(np.diff(x, axis=0), FOOT_POSITION.at(fps), f"{name} position")
    return sorted(out, key=lambda g: (g.frame, g.what))


def _replaced_steps(steps: np.ndarray, frames: list[int]) -> np.ndarray:
    """``steps`` with those at ``frames`` replaced by the median of their non-jump neighbours."""
    out = steps.copy()
    bad = set(frames)
    N = steps.shape[0]
    for k in frames:
        idx = [j for j in range(k - NEIGHBOURS, k + NEIGHBOURS + 1) if j not in bad and 0 <= j < N]
        out[k] = np.median(steps[idx], axis=0) if idx else 0.0
    return out


def repair_translation(x: np.ndarray, frames: list[int]) -> np.ndarray:
    """``x (T, D)`` rebuilt from its steps with the jump steps ``frames`` replaced
    (:func:`_replaced_steps`); ``x[0]`` is kept."""
    if not frames:
        return x.copy()
    steps = _replaced_steps(np.diff(x, axis=0), frames)
    return np.concatenate([x[:1], x[:1] + np.cumsum(steps, axis=0)], axis=0)


def repair_rotation(R: np.ndarray, frames: list[int]) -> np.ndarray:
    """``R (T, 3, 3)`` rebuilt from its world-frame steps with the jump steps ``frames`` replaced."""
    if not frames:
        return R.copy()
    steps = Rotation.from_rotvec(_replaced_steps(rotation_steps(R), frames)).as_matrix()
    out = np.empty_like(R)
    out[0] = R[0]
    for k in range(1, R.shape[0]):
        out[k] = steps[k - 1] @ out[k - 1]
    return out
