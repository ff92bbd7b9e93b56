"""What every gate builds on: the gate result, the clip's kinematics (MuJoCo C FK of ``qpos``:
CoM, sole sites, lowest point of every robot geom, foot-box corners) and interval helpers."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import mujoco
import numpy as np

from robots.t1.constants import FOOT_GEOMS, FOOT_SITES, T1_XML

TOUCH_Z = 0.01  # a geom point this close to the floor supports (for the polygon)
SLIP_TOUCH = 0.007  # a sole corner this close to the floor is touching (clip contact height)
CORNER_SIGNS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
BOTTOM = np.flatnonzero(CORNER_SIGNS[:, 2] < 0)  # the four sole corners of a foot box


@dataclass(frozen=True)
class GateResult:
    """One gate: passed, the measured value, its limit and a human-readable detail."""

    name: str
    passed: bool
    value: float
    limit: float
    detail: str = ""

    def __str__(self) -> str:
        flag = "PASS" if self.passed else "FAIL"
        return f"{flag} {self.name}: {self.value:.4g} (limit {self.limit:.4g}) {self.detail}"

    def missed(self) -> str:
        """``name value > limit``, or ``<`` for a gate that fails below its limit (the ZMP margin)."""
        return f"{self.name} {self.value:.3g} {'<' if self.value < self.limit else '>'} {self.limit:.3g}"

    def shortfall(self) -> str:
        """How a failed gate missed, one line: ``flight_gravity 0.89 > 0.15 (detail, cut at 100
        characters)``."""
        detail = self.detail if len(self.detail) <= 100 else self.detail[:97] + "..."
        return f"{self.missed()} ({detail})"


@dataclass(frozen=True)
class Kinematics:
    com: np.ndarray  # (T,3)
    sole: np.ndarray  # (T,2,3)
    geom_low: np.ndarray  # (T,G) lowest world z per robot collision geom
    geom_low_xy: np.ndarray  # (T,G,2) xy of that lowest point
    foot_corners: np.ndarray  # (T,2,8,3) corners of the foot boxes
    geom_names: tuple[str, ...]

    def foot_low(self) -> np.ndarray:
        """``(T, 2)`` lowest point of the left / right foot box."""
        return self.geom_low[:, [self.geom_names.index(g) for g in FOOT_GEOMS]]


@lru_cache(maxsize=1)
def model() -> mujoco.MjModel:
    """The T1 model (cached)."""
    return mujoco.MjModel.from_xml_path(str(T1_XML))


def _lowest_point(m: mujoco.MjModel, d: mujoco.MjData, g: int) -> np.ndarray:
    pos, R, size = d.geom_xpos[g], d.geom_xmat[g].reshape(3, 3), m.geom_size[g]
    gtype = m.geom_type[g]
    if gtype == mujoco.mjtGeom.mjGEOM_BOX:
        return pos - R @ (np.sign(R[2]) * size)
    if gtype == mujoco.mjtGeom.mjGEOM_SPHERE:
        return pos - np.array([0.0, 0.0, size[0]])
    if gtype == mujoco.mjtGeom.mjGEOM_CAPSULE:
        axis = R[:, 2]
        end = pos - np.sign(axis[2]) * axis * size[1] if axis[2] != 0 else pos
        return end - np.array([0.0, 0.0, size[0]])
    raise ValueError(f"quality: geom {m.geom(g).name} has unsupported type {gtype}")


def kinematics(qpos: np.ndarray) -> Kinematics:
    """FK of every frame: CoM, sole sites, lowest point of each robot geom, foot box corners."""
    m = model()
    if qpos.ndim != 2 or qpos.shape[1] != m.nq:
        raise ValueError(f"quality: qpos shape {qpos.shape}, expected (T, {m.nq})")
    if not np.all(np.isfinite(qpos)):
        raise ValueError("quality: qpos contains non-finite values")
    d = mujoco.MjData(m)
    geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] != 0]
    names = tuple(m.geom(g).name for g in geoms)
    foot_ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in FOOT_GEOMS]
    site_ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, s) for s in FOOT_SITES]
    T = qpos.shape[0]
    com = np.empty((T, 3))
    sole = np.empty((T, 2, 3))
    low = np.empty((T, len(geoms), 3))
    corners = np.empty((T, 2, 8, 3))
    for k in range(T):
        d.qpos[:] = qpos[k]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        com[k] = d.subtree_com[1]
        sole[k] = d.site_xpos[site_ids]
        for i, g in enumerate(geoms):
            low[k, i] = _lowest_point(m, d, g)
        for i, g in enumerate(foot_ids):
            R = d.geom_xmat[g].reshape(3, 3)
            corners[k, i] = d.geom_xpos[g] + (CORNER_SIGNS * m.geom_size[g]) @ R.T
    return Kinematics(com, sole, low[..., 2], low[..., :2], corners, names)


def clip_qpos(clip) -> np.ndarray:
    """``qpos (T, nq)`` of a :class:`~hybridmimic_rl.motion.clip.MotionClip` (root pose + hinges)."""
    return np.concatenate([clip.body_pos_w[:, 0], clip.body_quat_w[:, 0], clip.joint_pos], axis=1)


def stance_intervals(c: np.ndarray) -> list[tuple[int, int]]:
    """Contiguous runs ``[a, b)`` of True in a bool vector."""
    c = np.asarray(c, dtype=bool)
    edges = np.flatnonzero(np.diff(np.r_[0, c.astype(np.int8), 0]))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def runs_to_mask(runs: list, T: int) -> np.ndarray:
    """``(T,)`` bool, True on the frames ``[a, b)`` of every run (clipped to ``[0, T)``)."""
    out = np.zeros(T, dtype=bool)
    for a, b in runs:
        out[max(0, int(a)) : min(T, int(b))] = True
    return out


def com_z_acc(com_z: np.ndarray, fps: float) -> np.ndarray:
    """``(T,)`` CoM vertical acceleration per frame, the central second difference
    ``(z_{k+1} - 2 z_k + z_{k-1}) fps^2`` (unsmoothed; NaN on the first and last frame)."""
    out = np.full(com_z.shape[0], np.nan)
    out[1:-1] = (com_z[2:] - 2.0 * com_z[1:-1] + com_z[:-2]) * fps**2
    return out
