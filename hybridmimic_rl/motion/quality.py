"""Quality gates for reference clips (built-in synthesised and retargeted).

Every gate works on ``qpos (T, nq)`` (root position, wxyz root quaternion, 23 hinges), the clip
rate and the per-foot contact labels ``(T, 2)``; kinematics are MuJoCo C (``mj_kinematics``,
``mj_comPos``) on ``robots/t1/t1.xml``.

Gates
-----
* ``joint_limits``: every hinge inside its MJCF range (tolerance 1e-6 rad).
* ``floor_penetration``: lowest point of every robot collision geom (boxes by their 8 corners,
  capsules/spheres by their radius) at most 5 mm below ``z = 0``.
* ``stance_slip``: for each contiguous stance of each foot and each bottom corner of the foot box,
  the largest horizontal distance of that corner, over the stance frames where it touches the
  floor (``z < SLIP_TOUCH``), from where it first touched is below 2 cm. For a flat foot this is
  the slip of the sole; for a foot rolling about its toe edge (heel up) only the touching toe
  corners count, so the pivot itself is not slip.
* ``duration``: ``T / fps`` equal to the listed duration within one frame.
* ``zmp``: cart-table ZMP ``p = c_xy - c_z c_xy_ddot / (g + c_z_ddot)`` of the FK CoM (reduces
  to ``p = c - z_c c_ddot / g`` at constant height). ``c_ddot`` is the central second difference
  smoothed by the binomial kernel ``[1 4 6 4 1] / 16`` (light smoothing: it removes the 50 Hz
  finite-difference noise, a ~0.1 s window). On every frame with a foot labelled in contact, the
  ZMP must lie inside the support polygon (convex hull of the bottom corners of the feet in
  contact and of the lowest points of other geoms touching the floor, e.g. a kneeling knee) by
  at least ``ZMP_MARGIN``. Excluded: flight frames (no foot in contact), frames whose vertical
  contact force ``m (g + c_z_ddot)`` (unsmoothed) is below ``LOW_FORCE`` (25 %) of the weight
  (there the ZMP is 0/0: the feet unload/load around a flight phase, while contact labels from
  foot height and speed may still say "contact"), and the 2 frames on each side of those (their
  smoothed acceleration mixes in the take-off / touch-down impulse).
* ``contacts_alternate``: the feet's swing phases alternate left/right (walking).
* ``joint_speed``: every hinge speed (central differences) within ``constants.VELOCITY_LIMIT``
  (built-in clips).
* ``flight_gravity``: in every flight phase (no robot geom within ``TOUCH_Z`` of the floor for at
  least ``MIN_FLIGHT_FRAMES`` frames) the CoM height, fitted by a least-squares parabola over the
  phase without its first and last frame, has the vertical acceleration ``-g`` within
  ``FLIGHT_G_TOL`` (relative). A clip retargeted with the human's timing falls at ``-s g``
  (``s`` the spatial scale); Froude time scaling restores ``-g`` (``retarget.py``). Only applied
  to clips that have a flight phase.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import mujoco
import numpy as np
from scipy.ndimage import convolve1d
from scipy.spatial import ConvexHull

from hybridmimic_rl.motion.synth.com import LOW_FORCE, second_difference
from robots.t1.constants import FOOT_GEOMS, FOOT_SITES, GRAVITY, JOINT_NAMES, T1_XML, VELOCITY_LIMIT

JOINT_TOL = 1e-6
PENETRATION_MAX = 0.005
SLIP_MAX = 0.02
ZMP_MARGIN = 0.005
TOUCH_Z = 0.01  # a geom point this close to the floor supports (for the polygon)
SLIP_TOUCH = 0.007  # a sole corner this close to the floor is touching (clip contact height)
_CORNER_SIGNS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
SMOOTH_KERNEL = np.array([1.0, 4.0, 6.0, 4.0, 1.0]) / 16.0
MIN_FLIGHT_FRAMES = 5  # 0.1 s at 50 Hz: shorter airborne runs are too short to fit an acceleration
FLIGHT_G_TOL = 0.2  # |a_z + g| / g allowed in flight (marker noise, limbs moving relative to the CoM)


@dataclass(frozen=True)
class GateResult:
    name: str
    passed: bool
    value: float
    limit: float
    detail: str = ""

    def __str__(self) -> str:
        flag = "PASS" if self.passed else "FAIL"
        return f"{flag} {self.name}: {self.value:.4g} (limit {self.limit:.4g}) {self.detail}"


@dataclass(frozen=True)
class Kinematics:
    com: np.ndarray  # (T,3)
    sole: np.ndarray  # (T,2,3)
    geom_low: np.ndarray  # (T,G) lowest world z per robot collision geom
    geom_low_xy: np.ndarray  # (T,G,2) xy of that lowest point
    foot_corners: np.ndarray  # (T,2,8,3) corners of the foot boxes
    geom_names: tuple[str, ...]


@lru_cache(maxsize=1)
def _model() -> mujoco.MjModel:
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
    m = _model()
    if qpos.ndim != 2 or qpos.shape[1] != m.nq:
        raise ValueError(f"quality: qpos shape {qpos.shape}, expected (T, {m.nq})")
    if not np.all(np.isfinite(qpos)):
        raise ValueError("quality: qpos contains non-finite values")
    d = mujoco.MjData(m)
    geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] != 0]
    names = tuple(m.geom(g).name for g in geoms)
    foot_ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in FOOT_GEOMS]
    site_ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, s) for s in FOOT_SITES]
    signs = _CORNER_SIGNS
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
            corners[k, i] = d.geom_xpos[g] + (signs * m.geom_size[g]) @ R.T
    return Kinematics(com, sole, low[..., 2], low[..., :2], corners, names)


def gate_joint_limits(qpos: np.ndarray) -> GateResult:
    rng = _model().jnt_range[1:]
    q = qpos[:, 7:]
    viol = np.maximum(rng[:, 0] - q, q - rng[:, 1]).max()
    return GateResult("joint_limits", bool(viol <= JOINT_TOL), float(max(viol, 0.0)), JOINT_TOL, "rad")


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


def stance_intervals(c: np.ndarray) -> list[tuple[int, int]]:
    """Contiguous runs ``[a, b)`` of True in a bool vector."""
    c = np.asarray(c, dtype=bool)
    edges = np.flatnonzero(np.diff(np.r_[0, c.astype(np.int8), 0]))
    return list(zip(edges[::2], edges[1::2], strict=True))


def gate_slip(kin: Kinematics, contact: np.ndarray) -> GateResult:
    worst, where = 0.0, ""
    bottom = np.flatnonzero(_CORNER_SIGNS[:, 2] < 0)
    for foot in range(2):
        for a, b in stance_intervals(contact[:, foot] > 0.5):
            corners = kin.foot_corners[a:b, foot][:, bottom]  # (L, 4, 3)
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
    """Distance of ``p`` inside the convex hull of ``pts (k,2)`` (negative outside)."""
    hull = ConvexHull(pts)
    # hull.equations rows: n . x + off <= 0 inside, |n| = 1
    return float(-(hull.equations[:, :2] @ p + hull.equations[:, 2]).max())


def support_points(kin: Kinematics, k: int, contact: np.ndarray) -> np.ndarray:
    pts = []
    for foot in range(2):
        if contact[k, foot] > 0.5:
            c = kin.foot_corners[k, foot]
            pts.append(c[c[:, 2] <= c[:, 2].min() + TOUCH_Z, :2])
    touching = kin.geom_low[k] <= TOUCH_Z
    for g in np.flatnonzero(touching):
        if kin.geom_names[g] not in FOOT_GEOMS:
            pts.append(kin.geom_low_xy[k, g][None])
    pts = np.concatenate(pts, axis=0) if pts else np.zeros((0, 2))
    if len(pts) < 3 or np.linalg.matrix_rank(pts - pts.mean(0), tol=1e-6) < 2:
        return np.zeros((0, 2))
    return pts


def gate_zmp(kin: Kinematics, contact: np.ndarray, fps: float) -> GateResult:
    p, _ = zmp_trajectory(kin.com, fps)
    raw = (GRAVITY + second_difference(kin.com[:, 2:], 1.0 / fps)[:, 0]) / GRAVITY
    off = (contact.max(axis=1) <= 0.5) | (raw < LOW_FORCE)  # flight or (un)loading: no ZMP
    half = len(SMOOTH_KERNEL) // 2  # frames whose smoothed acceleration mixes in an `off` frame
    near_flight = convolve1d(off.astype(float), np.ones(2 * half + 1), mode="constant") > 0
    worst, where, checked = np.inf, "", 0
    for k in np.flatnonzero(~near_flight):
        pts = support_points(kin, k, contact)
        if len(pts) == 0:
            return GateResult("zmp", False, -np.inf, ZMP_MARGIN, f"frame {k}: degenerate support polygon")
        dist = signed_distance_inside(p[k], pts)
        checked += 1
        if dist < worst:
            worst, where = dist, f"frame {k}"
    if checked == 0:
        return GateResult("zmp", False, -np.inf, ZMP_MARGIN, "no stance frames")
    return GateResult("zmp", bool(worst >= ZMP_MARGIN), worst, ZMP_MARGIN,
                      f"m min distance inside support ({where}, {checked} frames)")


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


def flight_intervals(airborne: np.ndarray, min_frames: int = MIN_FLIGHT_FRAMES) -> list[tuple[int, int]]:
    """Runs ``[a, b)`` of airborne frames at least ``min_frames`` long."""
    return [(a, b) for a, b in stance_intervals(airborne) if b - a >= min_frames]


def flight_acceleration(z: np.ndarray, fps: float, a: int, b: int) -> float:
    """Vertical acceleration of ``z`` over the flight ``[a, b)``: ``2 c_2`` of the least-squares
    parabola ``c_0 + c_1 t + c_2 t^2`` through frames ``a+1 .. b-2`` (the first and last airborne
    frames are left out: there a foot has only just left, or is about to touch, the floor)."""
    k = np.arange(a + 1, b - 1)
    t = (k - k[0]) / fps
    c2 = np.polyfit(t, z[k], 2)[0]
    return float(2.0 * c2)


def gate_flight_gravity(com_z: np.ndarray, airborne: np.ndarray, fps: float) -> GateResult | None:
    """Worst ``|a_z + g| / g`` over the flight phases (None when the clip has none)."""
    phases = flight_intervals(np.asarray(airborne, dtype=bool))
    if not phases:
        return None
    acc = [flight_acceleration(com_z, fps, a, b) for a, b in phases]
    err = [abs(x + GRAVITY) / GRAVITY for x in acc]
    i = int(np.argmax(err))
    detail = "|a+g|/g; CoM z acc " + ", ".join(
        f"{x:.2f} m/s^2 (frames {a}-{b})" for x, (a, b) in zip(acc, phases, strict=True)
    )
    return GateResult("flight_gravity", bool(err[i] <= FLIGHT_G_TOL), float(err[i]), FLIGHT_G_TOL, detail)


def airborne_frames(kin: Kinematics) -> np.ndarray:
    """``(T,)`` True where no robot geom is within ``TOUCH_Z`` of the floor."""
    return kin.geom_low.min(axis=1) > TOUCH_Z


def run_gates(
    qpos: np.ndarray, fps: float, contact: np.ndarray, duration: float | None = None, zmp: bool = True,
    alternate: bool = False, speed: bool = False, flight: bool = True,
) -> list[GateResult]:
    """All applicable gates of one clip (``flight_gravity`` only if the clip has a flight phase)."""
    if contact.shape != (qpos.shape[0], 2):
        raise ValueError(f"quality: contact shape {contact.shape}, expected ({qpos.shape[0]}, 2)")
    kin = kinematics(qpos)
    out = [gate_joint_limits(qpos), gate_floor(kin), gate_slip(kin, contact)]
    if duration is not None:
        out.append(gate_duration(qpos.shape[0], fps, duration))
    if zmp:
        out.append(gate_zmp(kin, contact, fps))
    if alternate:
        out.append(gate_alternate(contact))
    if speed:
        out.append(gate_joint_speed(qpos, fps))
    if flight:
        g = gate_flight_gravity(kin.com[:, 2], airborne_frames(kin), fps)
        if g is not None:
            out.append(g)
    return out


def clip_qpos(clip) -> np.ndarray:
    """``qpos (T, nq)`` of a :class:`~hybridmimic_rl.motion.clip.MotionClip` (root pose + hinges)."""
    return np.concatenate([clip.body_pos_w[:, 0], clip.body_quat_w[:, 0], clip.joint_pos], axis=1)


def clip_gates(clip) -> list[GateResult]:
    """The gates a retargeted or imported clip must pass: joint limits, floor penetration, stance
    slip of its contact labels and, with a flight phase, flight gravity. ZMP and joint speed are
    left out: human motion retargeted by kinematics is not dynamically planned (docs/MOTIONS.md)."""
    return run_gates(clip_qpos(clip), clip.fps, clip.contact, zmp=False)
