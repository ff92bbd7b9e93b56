"""The smallest CoM change that puts the cart-table ZMP inside the support polygon.

The stance balance (:mod:`.retarget_balance`) needs a CoM path for the retargeted clip whose ZMP
``p = c_xy - z c_xy_ddot / (g + z_ddot)`` (the ZMP gate's model, :mod:`.quality.gates`) lies inside
the support of the feet on the floor. Pulling the ZMP to a reference point in the stance foot (the
built-in clips' preview control) moves the CoM by up to 34 cm on the library's clips, further than
the pinned legs reach. This module instead keeps the kinematic retarget's CoM ``c0`` wherever its
ZMP is already inside, and moves it only as far as the support requires:

    minimise  |c - c0|^2 + JERK |third difference of c / dt^3|^2
    subject to  n_j . p_k(c) <= -d_j - MARGIN  for every edge j of the support polygon of frame k

with ``p_k(c)`` linear in ``c`` at the fixed height path ``z``. The inequalities are handled by
an active-set penalty (``PENALTY``): an edge whose constraint the current solution violates joins
the least-squares problem as a row ``n_j . p_k = -d_j - MARGIN`` and stays in it (no cycling);
``ROUNDS`` rounds, each a sparse solve over both axes together (the polygon edges couple x and y).
The support of frame ``k``: the bottom corners of each stance foot (the schedule's, and on the
floor in the first pass) within 1 cm of that foot's lowest corner, as the gate takes them
(:func:`.quality.support_points`); a support without area (one foot on its toe edge) or a frame
with too little vertical force (below ``LOW_FORCE`` of the weight: the ZMP is 0/0) gets no row.
``MARGIN`` (2 cm) is more than the gate's 5 mm: the IK tracks the CoM to a few mm, and the ZMP
magnifies the tracking error's accelerations.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.ndimage import convolve1d
from scipy.spatial import ConvexHull

from robots.t1.constants import GRAVITY

from .quality import SMOOTH_KERNEL, Kinematics, support_points
from .synth.com import LOW_FORCE, second_difference

MARGIN = 0.02  # m: the ZMP is kept this far inside the support polygon (the gate asks 5 mm)
JERK = 1e-7  # weight of |c_dddot|^2 (m/s^3) against |c - c0|^2 (m): the preview's R
PENALTY = 1e4  # weight of an active support edge (m of ZMP) against |c - c0|^2
ROUNDS = 12  # active-set rounds
FLOOR_Z = 0.007  # m: a stance foot counts as support where its lowest point is this low (the label's)


def support_edges(points: np.ndarray) -> np.ndarray | None:
    """``(m, 3)`` rows ``(n_x, n_y, d)`` of the support polygon of ``points (n, 2)``, ``n . p + d <=
    0`` inside, ``|n| = 1``; None for a support without area (fewer than three points or collinear)."""
    if len(points) < 3 or np.linalg.matrix_rank(points - points.mean(axis=0), tol=1e-6) < 2:
        return None
    return ConvexHull(points).equations


def frame_supports(kin: Kinematics, stance: np.ndarray) -> list[np.ndarray | None]:
    """Per frame the support edges (:func:`support_edges`) of the stance feet on the floor."""
    on = np.asarray(stance, dtype=bool) & (kin.foot_low() < FLOOR_Z)
    return [support_edges(support_points(kin, k, on.astype(float))) for k in range(on.shape[0])]


def acceleration_operator(T: int, dt: float) -> sp.csr_matrix:
    """``(T, T)``: the ZMP gate's acceleration of one coordinate (:func:`.quality.smoothed_acc`: central
    second difference, the edge frames copying their neighbour, smoothed by ``SMOOTH_KERNEL`` with
    the edge values repeated) as a matrix, so the constraint sees the ZMP the gate measures."""
    D2 = np.zeros((T, T))
    i = np.arange(1, T - 1)
    D2[i, i - 1], D2[i, i], D2[i, i + 1] = 1.0, -2.0, 1.0
    D2[0], D2[-1] = D2[1], D2[-2]
    return sp.csr_matrix(convolve1d(D2, SMOOTH_KERNEL, axis=0, mode="nearest") / dt**2)


def zmp_operator(z: np.ndarray, dt: float) -> tuple[sp.csr_matrix, np.ndarray]:
    """``(Z, loaded)``: ``Z (T, T)`` maps one axis of the CoM to its cart-table ZMP at the height
    path ``z`` (the gate's model, :func:`.quality.zmp_trajectory`); ``loaded (T,)``: the frames
    whose vertical force, raw and smoothed, is at least ``LOW_FORCE`` of the weight (elsewhere the
    ZMP is 0/0 and the row of ``Z`` is zero)."""
    T = z.shape[0]
    acc = acceleration_operator(T, dt)
    denom = GRAVITY + acc @ z
    raw = GRAVITY + second_difference(z[:, None], dt)[:, 0]
    loaded = (denom >= LOW_FORCE * GRAVITY) & (raw >= LOW_FORCE * GRAVITY)
    loaded[:3], loaded[-3:] = False, False  # the gate judges neither the ends nor the frames next to them
    a = np.where(loaded, z / np.maximum(denom, 1e-9), 0.0)
    Z = sp.diags(loaded.astype(float)) @ (sp.eye(T) - sp.diags(a) @ acc)
    return Z.tocsr(), loaded


def constrained_com(c0: np.ndarray, z: np.ndarray, supports: list[np.ndarray | None], fps: float,
                    margin: float = MARGIN) -> np.ndarray:
    """``(T, 2)``: the CoM xy of the module docstring from the kinematic ``c0 (T, 2)`` at height
    ``z (T,)`` and the per-frame support edges ``supports`` (None: no constraint)."""
    T = c0.shape[0]
    dt = 1.0 / fps
    Z, loaded = zmp_operator(np.asarray(z, dtype=np.float64), dt)
    D3 = sp.diags([-1.0, 3.0, -3.0, 1.0], [0, 1, 2, 3], shape=(T - 3, T)) / dt**3
    # rows: [c_x - c0_x; c_y - c0_y; jerk_x; jerk_y]; variables: [c_x; c_y]
    A0 = sp.vstack([sp.eye(2 * T), sp.block_diag([np.sqrt(JERK) * D3, np.sqrt(JERK) * D3])]).tocsr()
    b0 = np.concatenate([c0[:, 0], c0[:, 1], np.zeros(2 * (T - 3))])
    frames = [k for k in range(T) if loaded[k] and supports[k] is not None]
    active: set[tuple[int, int]] = set()
    c = np.asarray(c0, dtype=np.float64).copy()
    for _ in range(ROUNDS):
        px, py = Z @ c[:, 0], Z @ c[:, 1]
        new = {(k, j) for k in frames for j, (nx, ny, d) in enumerate(supports[k])
               if nx * px[k] + ny * py[k] + d + margin > 1e-4}
        if not new - active:
            break
        active |= new
        rows = sorted(active)
        N = np.array([supports[k][j] for k, j in rows])
        K = np.array([k for k, _ in rows])
        sel = sp.csr_matrix((np.ones(len(rows)), (np.arange(len(rows)), K)), shape=(len(rows), T)) @ Z
        C = sp.hstack([sp.diags(N[:, 0]) @ sel, sp.diags(N[:, 1]) @ sel])
        A = sp.vstack([A0, np.sqrt(PENALTY) * C]).tocsc()
        b = np.concatenate([b0, np.sqrt(PENALTY) * -(N[:, 2] + margin)])
        x = spla.spsolve((A.T @ A).tocsc(), A.T @ b)
        c = np.column_stack([x[:T], x[T:]])
    return c
