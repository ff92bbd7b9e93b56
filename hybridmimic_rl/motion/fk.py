"""Forward kinematics of the T1 over a whole trajectory (MuJoCo C, exact) and quaternion helpers.

FK runs ``mujoco.mj_kinematics`` frame by frame on one ``MjData``; for a few hundred frames this
is a few milliseconds (measured in ``tests/test_motion_format.py``), exact by construction, and
needs no second kinematic model.  Quaternions are ``wxyz`` (MuJoCo's convention) throughout.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import mujoco
import numpy as np

from hybridmimic_rl.math.quat_np import quat_conj, quat_log, quat_mul
from robots.t1.constants import BODY_NAMES, FOOT_GEOMS, FOOT_SITES, JOINT_NAMES, T1_XML


@lru_cache(maxsize=4)
def load_model(model_path: str | Path = T1_XML) -> mujoco.MjModel:
    """The robot model (cached per path); checks it matches ``robots.t1.constants``."""
    model = mujoco.MjModel.from_xml_path(str(model_path))
    bodies = tuple(model.body(i).name for i in range(1, model.nbody))
    if bodies != BODY_NAMES:
        raise ValueError(f"{model_path}: body order {bodies} differs from constants.BODY_NAMES")
    hinges = tuple(model.joint(i).name for i in range(1, model.njnt))
    if hinges != JOINT_NAMES:
        raise ValueError(f"{model_path}: hinge order {hinges} differs from constants.JOINT_NAMES")
    return model


def joint_ranges(model: mujoco.MjModel | None = None) -> np.ndarray:
    """``(n, 2)`` hinge position limits [lower, upper] (rad), ``JOINT_NAMES`` order."""
    model = load_model() if model is None else model
    return np.array(model.jnt_range[1:], dtype=np.float64)


@dataclass(frozen=True)
class FKResult:
    """Per-frame kinematics. ``body_*``: ``(T, nb, .)`` world frame, world body excluded."""

    body_pos_w: np.ndarray  # (T, nb, 3)
    body_quat_w: np.ndarray  # (T, nb, 4) wxyz
    sole_pos_w: np.ndarray  # (T, 2, 3) left/right sole-site positions
    foot_min_z: np.ndarray  # (T, 2) lowest point of each foot box (world z)
    foot_corners_w: np.ndarray  # (T, 2, 8, 3) corners of each foot box (world)


def box_lowest_z(center: np.ndarray, xmat: np.ndarray, half_size: np.ndarray) -> np.ndarray:
    """Lowest world-z over the 8 corners of an oriented box: ``c_z - sum_i |R[2, i]| h_i``.

    ``center (..., 3)``, ``xmat (..., 3, 3)`` (box frame -> world), ``half_size (3,)``.
    """
    return center[..., 2] - np.abs(xmat[..., 2, :]) @ half_size


BOX_CORNERS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)


CONTACT_TIE = 1e-3  # m: box corners this close to the lowest one touch the floor together


def contact_point_velocity(corners: np.ndarray, dt: float) -> np.ndarray:
    """``(T, 2, 3)`` velocity of each foot's contact point: of the box corners within
    ``CONTACT_TIE`` of the lowest one at that frame, the one that moves least (differenced like
    :func:`finite_diff`: central, one-sided at the ends). For a flat foot it is the sole's
    velocity; a foot rolling about its toe edge has a still contact point (the toe corners), also
    on the frame where its heel starts to rise."""
    T = corners.shape[0]
    k = np.arange(T)
    prev, nxt = np.maximum(k - 1, 0), np.minimum(k + 1, T - 1)
    vel = (corners[nxt] - corners[prev]) / ((nxt - prev)[:, None, None, None] * dt)  # (T, 2, 8, 3)
    z = corners[..., 2]
    touching = z <= z.min(axis=2, keepdims=True) + CONTACT_TIE
    speed = np.where(touching, np.linalg.norm(vel, axis=-1), np.inf)
    pick = np.argmin(speed, axis=2)  # (T, 2)
    return np.take_along_axis(vel, pick[..., None, None], axis=2)[:, :, 0]


def forward_kinematics(
    root_pos: np.ndarray,
    root_quat_wxyz: np.ndarray,
    joint_pos: np.ndarray,
    model: mujoco.MjModel | None = None,
) -> FKResult:
    """Body poses for every frame. ``joint_pos (T, n)`` must be in ``JOINT_NAMES`` order."""
    model = load_model() if model is None else model
    T = joint_pos.shape[0]
    if root_pos.shape != (T, 3) or root_quat_wxyz.shape != (T, 4) or joint_pos.shape[1] != model.nq - 7:
        raise ValueError(
            f"forward_kinematics: shapes root_pos {root_pos.shape}, root_quat {root_quat_wxyz.shape}, "
            f"joint_pos {joint_pos.shape}; expected (T,3), (T,4), (T,{model.nq - 7})"
        )
    data = mujoco.MjData(model)
    nb = model.nbody - 1
    geom_ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in FOOT_GEOMS]
    site_ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, s) for s in FOOT_SITES]
    for gid in geom_ids:
        if model.geom_type[gid] != mujoco.mjtGeom.mjGEOM_BOX:
            raise ValueError(f"foot geom {model.geom(gid).name} is not a box; contact height needs a box")
    half = [np.array(model.geom_size[g], dtype=np.float64) for g in geom_ids]
    pos = np.empty((T, nb, 3))
    quat = np.empty((T, nb, 4))
    sole = np.empty((T, 2, 3))
    foot_z = np.empty((T, 2))
    corners = np.empty((T, 2, 8, 3))
    qpos = np.concatenate([root_pos, root_quat_wxyz, joint_pos], axis=1).astype(np.float64)
    for t in range(T):
        data.qpos[:] = qpos[t]
        mujoco.mj_kinematics(model, data)
        pos[t] = data.xpos[1:]
        quat[t] = data.xquat[1:]
        for k in range(2):
            sole[t, k] = data.site_xpos[site_ids[k]]
            xmat = data.geom_xmat[geom_ids[k]].reshape(3, 3)
            foot_z[t, k] = box_lowest_z(data.geom_xpos[geom_ids[k]], xmat, half[k])
            corners[t, k] = data.geom_xpos[geom_ids[k]] + (BOX_CORNERS * half[k]) @ xmat.T
    return FKResult(body_pos_w=pos, body_quat_w=quat, sole_pos_w=sole, foot_min_z=foot_z,
                    foot_corners_w=corners)


def finite_diff(x: np.ndarray, dt: float) -> np.ndarray:
    """Time derivative along axis 0: central differences inside, one-sided at the two ends."""
    if x.shape[0] < 2:
        raise ValueError(f"finite differences need at least 2 frames, got {x.shape[0]}")
    return np.gradient(x, dt, axis=0)


def angular_velocity_w(quat_wxyz: np.ndarray, dt: float) -> np.ndarray:
    """World-frame angular velocity from a quaternion sequence ``(T, ..., 4)``.

    ``q_{t+1} = dq ⊗ q_{t-1}`` with ``dq`` a world-frame rotation: ``omega_t = log(dq) / (2 dt)``
    (central), one-sided ``log(q_1 ⊗ q_0^*) / dt`` and ``log(q_T ⊗ q_{T-1}^*) / dt`` at the ends —
    the rotational counterpart of :func:`finite_diff`.
    """
    T = quat_wxyz.shape[0]
    if T < 2:
        raise ValueError(f"finite differences need at least 2 frames, got {T}")
    w = np.empty(quat_wxyz.shape[:-1] + (3,))
    w[0] = quat_log(quat_mul(quat_wxyz[1], quat_conj(quat_wxyz[0]))) / dt
    w[-1] = quat_log(quat_mul(quat_wxyz[-1], quat_conj(quat_wxyz[-2]))) / dt
    if T > 2:
        w[1:-1] = quat_log(quat_mul(quat_wxyz[2:], quat_conj(quat_wxyz[:-2]))) / (2.0 * dt)
    return w
