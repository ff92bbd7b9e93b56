"""Pose and support gates: joint limits (and their margin), joint speed, floor penetration, stance
slip of the contact labels, duration, cart-table ZMP inside the support polygon, a vertical
contact force that never pulls, alternating swings. See the package docstring for each gate's definition."""

from __future__ import annotations

import numpy as np
from scipy.ndimage import convolve1d
from scipy.spatial import ConvexHull

from hybridmimic_rl.motion.synth.com import LOW_FORCE, second_difference
from robots.t1.constants import FOOT_GEOMS, GRAVITY, JOINT_NAMES, VELOCITY_LIMIT

from .kin import BOTTOM, SLIP_TOUCH, TOUCH_Z, GateResult, Kinematics, com_z_acc, model, stance_intervals

JOINT_TOL = 1e-6
PENETRATION_MAX = 0.005
SLIP_MAX = 0.02
ZMP_MARGIN = 0.005
SMOOTH_KERNEL = np.array([1.0, 4.0, 6.0, 4.0, 1.0]) / 16.0
# weights: the FK CoM's second difference on the built-in clips' ballistic flights (force 0 exactly)
# is at most 0.0068 weight below 0; 0.05 weight is 0.2 mm of z_{k+1} - 2 z_k + z_{k-1} at 50 fps
FORCE_TOL = 0.05


def gate_joint_limits(qpos: np.ndarray) -> GateResult:
    rng = model().jnt_range[1:]
    q = qpos[:, 7:]
    viol = np.maximum(rng[:, 0] - q, q - rng[:, 1]).max()
    return GateResult("joint_limits", bool(viol <= JOINT_TOL), float(max(viol, 0.0)), JOINT_TOL, "rad")


def joint_limit_margin(qpos: np.ndarray) -> tuple[float, str, int]:
    """Smallest distance (rad) of any hinge, over all frames, to the nearer end of its MJCF range
    (negative: outside), the joint's name and the frame."""
    rng = model().jnt_range[1:]
    q = qpos[:, 7:]
    margin = np.minimum(q - rng[:, 0], rng[:, 1] - q)
    k, j = np.unravel_index(np.argmin(margin), margin.shape)
    return float(margin[k, j]), JOINT_NAMES[j], int(k)


def gate_joint_speed(qpos: np.ndarray, fps: float) -> GateResult:
    """Largest ``|q_dot| / VELOCITY_LIMIT`` over hinges and frames (central differences) <= 1."""
    qd = np.gradient(qpos[:, 7:], 1.0 / fps, axis=0)
    ratio = np.abs(qd) / VELOCITY_LIMIT
    k, j = np.unravel_index(np.argmax(ratio), ratio.shape)
    return GateResult("joint_speed", bool(ratio[k, j] <= 1.0), float(ratio[k, j]), 1.0,
                      f"x limit ({JOINT_NAMES[j]}, frame {k})")


def gate_floor(kin: Kinematics) -> GateResult:
    depth = max(0.0, float(-kin.geom_low.min()))
    k, g = np.unravel_index(np.argmin(kin.geom_low), kin.geom_low.shape)
    return GateResult("floor_penetration", bool(depth <= PENETRATION_MAX), float(depth), PENETRATION_MAX,
                      f"m (geom {kin.geom_names[g]}, frame {k})")


def gate_slip(kin: Kinematics, contact: np.ndarray) -> GateResult:
    worst, where = 0.0, ""
    for foot in range(2):
        for a, b in stance_intervals(contact[:, foot] > 0.5):
            corners = kin.foot_corners[a:b, foot][:, BOTTOM]  # (L, 4, 3)
            for j in range(corners.shape[1]):
                touching = np.flatnonzero(corners[:, j, 2] < SLIP_TOUCH)
                if touching.size < 2:
                    continue
                xy = corners[touching, j, :2]
                s = float(np.linalg.norm(xy - xy[0], axis=1).max())
                if s > worst:
                    worst, where = s, f"foot {foot} frames {a}-{b}"
    return GateResult("stance_slip", bool(worst < SLIP_MAX), worst, SLIP_MAX, f"m {where}")


def gate_duration(T: int, fps: float, expected: float) -> GateResult:
    dur = T / fps
    return GateResult("duration", bool(abs(dur - expected) <= 1.0 / fps + 1e-9), dur, expected, "s")


def smoothed_acc(x: np.ndarray, dt: float) -> np.ndarray:
    """Central second difference along axis 0 (edges copy their neighbour), smoothed by
    ``SMOOTH_KERNEL`` (edge values repeated)."""
    acc = np.zeros_like(x, dtype=np.float64)
    acc[1:-1] = (x[2:] - 2.0 * x[1:-1] + x[:-2]) / dt**2
    acc[0], acc[-1] = acc[1], acc[-2]
    return convolve1d(acc, SMOOTH_KERNEL, axis=0, mode="nearest")


def zmp_trajectory(com: np.ndarray, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Cart-table ZMP ``(T,2)`` of a CoM path ``(T,3)`` with smoothed accelerations, and the
    vertical contact force per unit weight ``(g + c_z_ddot) / g`` ``(T,)``."""
    acc = smoothed_acc(com, 1.0 / fps)
    denom = GRAVITY + acc[:, 2]
    zmp = com[:, :2] - (com[:, 2] / np.where(np.abs(denom) > 1e-9, denom, 1e-9))[:, None] * acc[:, :2]
    return zmp, denom / GRAVITY


def signed_distance_inside(p: np.ndarray, pts: np.ndarray) -> float:
    """Distance of ``p`` inside the convex hull of ``pts (k,2)`` (negative outside). A support
    without area (one foot on its toe edge: collinear points, or a single point) has no inside:
    the distance is minus the distance of ``p`` to that segment or point (0 on it); no points:
    ``-inf``."""
    pts = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
    if len(pts) == 0:
        return -np.inf
    centre = pts.mean(axis=0)
    if len(pts) >= 3 and np.linalg.matrix_rank(pts - centre, tol=1e-6) == 2:
        hull = ConvexHull(pts)
        # hull.equations rows: n . x + off <= 0 inside, |n| = 1
        return float(-(hull.equations[:, :2] @ p + hull.equations[:, 2]).max())
    u = np.linalg.svd(pts - centre)[2][0]  # the segment's direction
    s = (pts - centre) @ u
    a, b = centre + s.min() * u, centre + s.max() * u
    t = float(np.clip(np.dot(p - a, b - a) / max(float(np.dot(b - a, b - a)), 1e-18), 0.0, 1.0))
    return -float(np.linalg.norm(p - (a + t * (b - a))))


def support_points(kin: Kinematics, k: int, contact: np.ndarray) -> np.ndarray:
    """``(n, 2)`` floor points of the support at frame ``k``: the bottom corners of each foot
    labelled in contact that lie within ``TOUCH_Z`` of that foot's lowest corner (4 for a flat
    foot, 2 for a foot on its toe or heel edge), and the lowest point of every other robot geom
    within ``TOUCH_Z`` of the floor (a knee)."""
    pts = []
    for foot in range(2):
        if contact[k, foot] > 0.5:
            c = kin.foot_corners[k, foot]
            pts.append(c[c[:, 2] <= c[:, 2].min() + TOUCH_Z, :2])
    touching = kin.geom_low[k] <= TOUCH_Z
    for g in np.flatnonzero(touching):
        if kin.geom_names[g] not in FOOT_GEOMS:
            pts.append(kin.geom_low_xy[k, g][None])
    return np.concatenate(pts, axis=0) if pts else np.zeros((0, 2))


def zmp_frames(kin: Kinematics, contact: np.ndarray, fps: float) -> np.ndarray:
    """``(T,)`` True on the frames the ZMP gate judges: at least one foot labelled in contact,
    the vertical contact force ``m (g + z_ddot)`` (unsmoothed) at least ``LOW_FORCE`` of the
    weight, and the same on the two frames either side (whose accelerations the smoothing mixes
    in). The first and last frame have no central second difference (the acceleration there is
    a copy of its neighbour's): no ZMP there either, nor on the two frames next to them."""
    raw = (GRAVITY + second_difference(kin.com[:, 2:], 1.0 / fps)[:, 0]) / GRAVITY
    off = (contact.max(axis=1) <= 0.5) | (raw < LOW_FORCE)  # flight or (un)loading: no ZMP
    off[[0, -1]] = True  # no central second difference at the clip's ends
    half = len(SMOOTH_KERNEL) // 2  # frames whose smoothed acceleration mixes in an `off` frame
    return convolve1d(off.astype(float), np.ones(2 * half + 1), mode="constant") == 0


def gate_zmp(kin: Kinematics, contact: np.ndarray, fps: float) -> GateResult:
    """Smallest distance of the cart-table ZMP inside the support (:func:`support_points`,
    :func:`signed_distance_inside`) over the judged frames (:func:`zmp_frames`) >= ``ZMP_MARGIN``."""
    p, _ = zmp_trajectory(kin.com, fps)
    judged = np.flatnonzero(zmp_frames(kin, contact, fps))
    if judged.size == 0:
        return GateResult("zmp", False, -np.inf, ZMP_MARGIN, "no loaded stance frames")
    dist = np.empty(judged.size)
    line = 0
    for i, k in enumerate(judged):
        pts = support_points(kin, int(k), contact)
        dist[i] = signed_distance_inside(p[k], pts)
        line += int(len(pts) < 3 or np.linalg.matrix_rank(pts - pts.mean(0), tol=1e-6) < 2)
    w = int(np.argmin(dist))
    below = int((dist < ZMP_MARGIN).sum())
    detail = f"m min distance inside support (frame {judged[w]}, {judged.size} frames"
    detail += f"; {below} below {1000 * ZMP_MARGIN:.0f} mm" if below else ""
    detail += f"; {line} with a support of no area, a foot on its toe or heel edge" if line else ""
    return GateResult("zmp", bool(dist[w] >= ZMP_MARGIN), float(dist[w]), ZMP_MARGIN, detail + ")")


def vertical_force(com_z: np.ndarray, fps: float) -> np.ndarray:
    """``(T,)`` total vertical contact force per unit weight ``(g + c_z_ddot) / g``, ``c_z_ddot`` the
    unsmoothed central second difference (:func:`.kin.com_z_acc`; NaN on the first and last frame)."""
    return (GRAVITY + com_z_acc(np.asarray(com_z, dtype=np.float64), fps)) / GRAVITY


def gate_vertical_force(kin: Kinematics, contact: np.ndarray, fps: float) -> GateResult:
    """The floor only pushes: ``m (g + c_z_ddot) >= -FORCE_TOL`` weight on every frame with a central
    second difference (all but the first and last). If the CoM acceleration is ``>= -g`` at every
    instant, its central second difference, a triangle-weighted mean over ``[t_{k-1}, t_{k+1}]``,
    is too, so the rule holds on flight, take-off and touch-down frames as well (in a flight the
    force is 0; :mod:`.flight` judges how close). The value is the smallest force (in weights)."""
    f = vertical_force(kin.com[:, 2], fps)
    if f.size < 3:
        return GateResult("vertical_force", True, 0.0, -FORCE_TOL, "weight (no frame to judge)")
    inner = f[1:-1]
    k = int(np.argmin(inner)) + 1
    bad = np.flatnonzero(inner < -FORCE_TOL) + 1
    where = "in contact" if contact[k].max() > 0.5 else "both feet labelled off"
    detail = f"weight, min at frame {k} ({where})"
    if bad.size:
        shown = ", ".join(str(int(j)) for j in bad[:8]) + (" ..." if bad.size > 8 else "")
        detail += f"; {bad.size} frames below -{FORCE_TOL:g}: {shown}"
    low = float(inner.min())
    return GateResult("vertical_force", bool(low >= -FORCE_TOL), low, -FORCE_TOL, detail)


def swing_sequence(contact: np.ndarray, min_frames: int = 3) -> list[int]:
    """Feet (0/1) in the order their swing phases (>= ``min_frames`` off the ground) start."""
    events = []
    for foot in range(2):
        for a, b in stance_intervals(contact[:, foot] < 0.5):
            if b - a >= min_frames:
                events.append((a, foot))
    return [f for _, f in sorted(events)]


def gate_alternate(contact: np.ndarray, min_swings: int = 3) -> GateResult:
    seq = swing_sequence(contact)
    repeats = sum(1 for i in range(1, len(seq)) if seq[i] == seq[i - 1])
    ok = repeats == 0 and len(seq) >= min_swings
    return GateResult("contacts_alternate", ok, float(repeats), 0.0, f"swing order {seq}")
