"""Per-frame IK targets of the retargeter, with the stance feet pinned.

Scale: ``s = T1 hip-to-sole length / human hip-to-knee-to-ankle length + ankle height``; legs and
arms are placed *relative to the T1 hips and shoulders* (limb vectors scaled by ``s``), so the
T1's wider hips keep their width.

Stance pinning (the contact schedule of :mod:`.retarget_contacts`): during each stance the foot's
toe edge stays where the foot landed (xy and heading of the stance's first ``LAND_FRAMES``
frames), on ``z = 0``; the foot is flat or, in toe-off, rolls about that edge (heel up). Around a
stance the target blends from the pin to the human foot over ``BLEND`` frames (minimum jerk). In
swing the sole height is the human ankle's height above the level it had in the stances before
and after (linear in between), the pitched foot box is kept above the floor, and once clear of
the stance blend its lowest point is as high as the human foot's (scaled), at least
``SWING_CLEAR``, so a swing foot is not labelled as touching by the clip's height threshold.

Reach: where a pinned sole is further from its T1 hip than the T1 leg reaches (the human stands
taller than the T1's legs allow, or rises on a heel the flat T1 foot cannot lift), the pelvis and
everything above it is lowered (:func:`lower_to_reach`), so the IK does not pull the foot off
its pin.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from robots.t1.constants import T1_XML

from .quality import stance_intervals
from .retarget_contacts import foot_heights
from .retarget_keypoints import frame_from_axes

TOE_EDGE = 0.1115  # m, foot-box half length (sole site to toe/heel edge)
BLEND = 4  # frames over which stance pinning fades in/out (position)
BLEND_TURN = 8  # frames over which the pinned heading and pitch fade into the human foot's after lift-off
HEEL_RAMP = 5  # frames over which a stance foot's heel lift fades in after the other foot lands
HEEL_DOWN = 10  # frames over which the heel of the foot that stays comes down before the other lifts
LAND_FRAMES = 3  # frames at the start of a stance that set where the foot is pinned
SWING_CLEAR = 0.012  # m, lowest foot point above the floor in swing (the clip labels contact below 7 mm)
CLEAR_SMOOTH = 5  # frames: moving average of the human foot clearance (the toe tip is a noisy keypoint)
REACH = 0.96  # share of the straight-leg hip-to-sole length a stance leg may reach
LOWER_MAX = 0.08  # m: most the pelvis target is lowered to keep a pinned sole within reach


@dataclass(frozen=True)
class T1Dims:
    """T1 lengths used for the scaling (zero pose FK)."""

    hip_to_sole: float  # hip pitch axis to sole site, straight leg
    hip_half_width: float
    upper_arm: float  # shoulder (AL2) to elbow (hand_link origin)
    forearm: float  # elbow to hand site
    shoulder_in_trunk: np.ndarray  # (2,3) AL2 origins in the trunk frame
    waist_in_trunk: np.ndarray  # (3,)


def t1_dims() -> T1Dims:
    m = mujoco.MjModel.from_xml_path(str(T1_XML))
    d = mujoco.MjData(m)
    q = np.zeros(m.nq)
    q[3] = 1.0
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    hip = d.body("Hip_Pitch_Left").xpos
    sole = d.site("left_sole").xpos
    sh = np.stack([d.body("AL2").xpos, d.body("AR2").xpos])
    el = d.body("left_hand_link").xpos
    return T1Dims(
        hip_to_sole=float(hip[2] - sole[2]), hip_half_width=float(hip[1]),
        upper_arm=float(np.linalg.norm(el - sh[0])),
        forearm=float(np.linalg.norm(d.site("left_hand").xpos - el)),
        shoulder_in_trunk=sh - d.xpos[1], waist_in_trunk=d.body("Waist").xpos - d.xpos[1],
    )


def leg_scale(kp: dict[str, np.ndarray], dims: T1Dims) -> float:
    """Spatial scale ``s = T1 hip-to-sole length / human hip-to-knee-to-ankle length + ankle height``."""
    thigh = np.linalg.norm(kp["l_hip"] - kp["l_knee"], axis=1)
    shank = np.linalg.norm(kp["l_knee"] - kp["l_ankle"], axis=1)
    return float(dims.hip_to_sole / (np.median(thigh + shank) + np.percentile(kp["l_ankle"][:, 2], 5)))


def stance_level(z: np.ndarray, stance: np.ndarray) -> np.ndarray:
    """``(T,)`` reference height: each stance's median of ``z``, linear across the swings between
    stances, constant before the first and after the last (``z`` itself if there is no stance)."""
    runs = stance_intervals(stance)
    if not runs:
        return np.full_like(z, np.percentile(z, 5))
    knots_t, knots_v = [], []
    for a, b in runs:
        level = float(np.median(z[a:b]))
        knots_t += [a, b - 1]
        knots_v += [level, level]
    return np.interp(np.arange(z.shape[0]), knots_t, knots_v)


def min_jerk(x: np.ndarray) -> np.ndarray:
    """``10 x^3 - 15 x^4 + 6 x^5`` on ``[0, 1]`` (clipped)."""
    x = np.clip(x, 0.0, 1.0)
    return x**3 * (10.0 - 15.0 * x + 6.0 * x**2)


def neighbour_stances(st: np.ndarray, after_lift: int = BLEND
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per frame: the last stance frame at or before it and the first at or after it (``-1``:
    none), and their pin weights: 1 inside a stance, fading with a minimum-jerk ramp away from
    it, over ``after_lift`` frames after a stance and ``BLEND`` frames before one; where both
    fade in, they are scaled to sum to at most 1."""
    T = st.shape[0]
    k = np.arange(T)
    idx = np.flatnonzero(st)
    if idx.size == 0:
        return np.full(T, -1), np.full(T, -1), np.zeros(T), np.zeros(T)
    pos = np.searchsorted(idx, k, side="right")
    prev = np.where(pos > 0, idx[np.clip(pos - 1, 0, idx.size - 1)], -1)
    pos = np.searchsorted(idx, k, side="left")
    nxt = np.where(pos < idx.size, idx[np.clip(pos, 0, idx.size - 1)], -1)
    w_prev = np.where(prev >= 0, 1.0 - min_jerk((k - prev) / (after_lift + 1.0)), 0.0)
    w_next = np.where((nxt >= 0) & (nxt != prev), 1.0 - min_jerk((nxt - k) / (BLEND + 1.0)), 0.0)
    total = w_prev + w_next
    scale = np.where(total > 1.0, 1.0 / np.maximum(total, 1e-12), 1.0)
    return prev, nxt, w_prev * scale, w_next * scale


def pin_weight(st: np.ndarray) -> np.ndarray:
    """``(T,)`` 1 inside every stance, fading to 0 over the ``BLEND`` frames on either side."""
    _, _, w_prev, w_next = neighbour_stances(st)
    return w_prev + w_next


def heel_allowance(other: np.ndarray, n: int = HEEL_RAMP, own: np.ndarray | None = None,
                   down: int = HEEL_DOWN) -> np.ndarray:
    """``(T,)`` in [0, 1]: 0 while the other foot ``other (T,)`` is off the floor, rising with a
    minimum-jerk ramp over ``n`` frames after it lands (the heel of a single-support foot stays
    down: a foot on its toe edge alone is a support of no area, where no ZMP margin exists).

    With this foot's own stance ``own (T,)``: where the other foot's stance ends before this one's
    (this foot will stand alone next) or on the same frame inside the clip (a two-footed
    take-off), the allowance also falls with a minimum-jerk ramp over the last ``down`` frames of
    the double support, to 0 on the other foot's last stance frame. So in a double support only
    the foot that leaves first stands on its toe edge: two toe edges side by side are a support a
    few mm deep (backstep_cmu's rolling-off step, jump_cmu's push-off; docs/MOTIONS.md "Gates of
    the mocap clips"), and a two-footed jump pushes off flat-footed. Earlier in the double support
    the heel is free (a foot landing toe first, walking backwards, lowers its heel). Where both
    stances run to the clip's last frame both heels may lift."""
    out = np.zeros(other.shape[0])
    own_end = None if own is None else stance_ends(own)
    for a, b in stance_intervals(other):
        k = np.arange(b - a)
        out[a:b] = min_jerk(np.clip((k + 1) / max(n, 1), 0.0, 1.0))
        if own_end is not None:
            fall = min_jerk(np.clip((b - a - 1 - k) / max(down, 1), 0.0, 1.0))
            stays = (own_end[a:b] > b) | ((own_end[a:b] == b) & (b < other.shape[0]))
            out[a:b] = np.where(stays, out[a:b] * fall, out[a:b])
    return out


def stance_ends(st: np.ndarray) -> np.ndarray:
    """``(T,)`` per stance frame the end ``b`` of its stance run ``[a, b)``; -1 off stance."""
    out = np.full(st.shape[0], -1)
    for a, b in stance_intervals(st):
        out[a:b] = b
    return out


def foot_targets(kp: dict[str, np.ndarray], s: str, ankle: np.ndarray, st: np.ndarray, clear: np.ndarray,
                 heel: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Sole position, yaw and pitch targets of foot ``s`` (``"l"``/``"r"``) from its T1-placed
    ankle ``(T,3)``, its stance ``st (T,)`` and the human foot's clearance ``clear (T,)`` (its
    lowest point above the floor, scaled to the T1).

    In a stance the toe edge of the foot box stays where the foot landed, on the floor, at the
    landing heading; the foot is flat, or rolls about that edge (heel up) as far as the human
    foot pitches up from its stance median (toe-off). Outside a stance the pinned poses of the
    stance frames before and after blend into the human foot's pose over ``BLEND`` frames (its
    heading and pitch over ``BLEND_TURN`` frames after a lift-off). ``heel (T,)`` in [0, 1]
    (:func:`heel_allowance`): the share of the human heel lift the stance foot makes (all of it
    if None)."""
    foot_v = kp[f"{s}_toe"] - kp[f"{s}_ankle"]
    fwd = np.cross(kp[f"{s}_foot_left"], [0.0, 0.0, 1.0])
    yaw = np.unwrap(np.arctan2(fwd[:, 1], fwd[:, 0]))
    along = np.einsum("ti,ti->t", foot_v[:, :2], fwd[:, :2] / np.linalg.norm(fwd[:, :2], axis=1)[:, None])
    pitch = np.arctan2(-foot_v[:, 2], along)
    pitch = pitch - (np.median(pitch[st]) if st.any() else np.median(pitch))
    sole = np.column_stack([ankle[:, :2], np.maximum(ankle[:, 2] - stance_level(ankle[:, 2], st), 0.0)])
    pin_sole, pin_yaw, pin_pitch = sole.copy(), yaw.copy(), np.zeros_like(pitch)
    for a, b in stance_intervals(st):
        land = slice(a, min(b, a + LAND_FRAMES))
        y = float(np.mean(yaw[land]))
        heading = np.array([np.cos(y), np.sin(y)])
        toe = sole[land, :2].mean(axis=0) + TOE_EDGE * heading  # the pinned toe edge
        p = np.clip(pitch[a:b], 0.0, None) * (1.0 if heel is None else heel[a:b])  # heel up only
        pin_sole[a:b, :2] = toe - TOE_EDGE * np.cos(p)[:, None] * heading
        pin_sole[a:b, 2] = TOE_EDGE * np.sin(p)
        pin_yaw[a:b], pin_pitch[a:b] = y, p
    prev, nxt, wp, wn = neighbour_stances(st)
    w = wp + wn
    out_sole = (1 - w)[:, None] * sole
    for j, wj in ((prev, wp), (nxt, wn)):
        out_sole = out_sole + wj[:, None] * pin_sole[np.maximum(j, 0)]
    prev, nxt, vp, vn = neighbour_stances(st, BLEND_TURN)  # after lift-off the foot turns gently
    out_pitch, out_yaw = (1 - vp - vn) * pitch, (1 - vp - vn) * yaw
    for j, vj in ((prev, vp), (nxt, vn)):
        out_pitch = out_pitch + vj * pin_pitch[np.maximum(j, 0)]
        out_yaw = out_yaw + vj * pin_yaw[np.maximum(j, 0)]
    # keep the pitched foot box above the floor (its toe/heel edge sits TOE_EDGE from the sole) by
    # as much as the human foot clears it, at least SWING_CLEAR once clear of the stance blend
    floor = TOE_EDGE * np.abs(np.sin(out_pitch)) + np.maximum(clear, SWING_CLEAR) * (1 - w)
    out_sole[:, 2] = np.where(st, out_sole[:, 2], np.maximum(out_sole[:, 2], floor))
    return {"sole": out_sole, "yaw": out_yaw, "pitch": out_pitch, "pin": w}


def smooth(x: np.ndarray, n: int) -> np.ndarray:
    """Moving average of ``x (T, ...)`` over ``n`` frames along axis 0 (edges repeated)."""
    h = n // 2
    pad = np.concatenate([np.repeat(x[:1], h, axis=0), x, np.repeat(x[-1:], h, axis=0)], axis=0)
    return np.stack([pad[k : k + x.shape[0]] for k in range(2 * h + 1)]).mean(axis=0)


def build_targets(kp: dict[str, np.ndarray], fps: float, dims: T1Dims, stance: np.ndarray, scale: float,
                  flat_single: bool = False) -> dict[str, np.ndarray]:
    """Per-frame IK targets (pelvis pose, trunk orientation, knees, soles with yaw/pitch, elbows,
    hands) of keypoints ``kp`` (at ``fps``) at spatial ``scale``, the feet pinned on ``stance (T,2)``.
    ``flat_single``: a stance foot lifts its heel only once the other foot stands, and not while
    the other foot rolls off before it (:func:`heel_allowance`; the stance balance,
    :mod:`.retarget_balance`, needs a support with area)."""
    arm_h = np.median(np.linalg.norm(kp["l_shoulder"] - kp["l_elbow"], axis=1))
    fore_h = np.median(np.linalg.norm(kp["l_elbow"] - kp["l_hand"], axis=1))
    hip_c = 0.5 * (kp["l_hip"] + kp["r_hip"])
    R_pelvis = frame_from_axes(kp["l_hip"] - kp["r_hip"], kp["spine"] - kp["hips"])
    R_trunk = frame_from_axes(kp["l_shoulder"] - kp["r_shoulder"], kp["neck"] - kp["spine"])
    pelvis = hip_c * scale
    tg: dict[str, np.ndarray] = {"pelvis": pelvis, "pelvis_R": R_pelvis, "trunk_R": R_trunk}
    trunk_pos = pelvis - np.einsum("tij,j->ti", R_trunk, dims.waist_in_trunk)
    clearance = smooth(foot_heights(kp, fps, ("ankle", "toe", "toe_end")), CLEAR_SMOOTH)
    for i, s in enumerate("lr"):
        sign = 1.0 if s == "l" else -1.0
        hip_t1 = pelvis + np.einsum("tij,j->ti", R_pelvis, [0.0, sign * dims.hip_half_width, 0.0])
        tg[f"{s}_knee"] = hip_t1 + scale * (kp[f"{s}_knee"] - kp[f"{s}_hip"])
        ankle = hip_t1 + scale * (kp[f"{s}_ankle"] - kp[f"{s}_hip"])
        heel = heel_allowance(stance[:, 1 - i], own=stance[:, i]) if flat_single else None
        for key, v in foot_targets(kp, s, ankle, stance[:, i], scale * clearance[:, i], heel).items():
            tg[f"{s}_{key}"] = v
        sh_t1 = trunk_pos + np.einsum("tij,j->ti", R_trunk, dims.shoulder_in_trunk[i])
        up_dir = kp[f"{s}_elbow"] - kp[f"{s}_shoulder"]
        tg[f"{s}_elbow"] = sh_t1 + up_dir * (dims.upper_arm / arm_h)
        tg[f"{s}_hand"] = tg[f"{s}_elbow"] + (kp[f"{s}_hand"] - kp[f"{s}_elbow"]) * (dims.forearm / fore_h)
    lower_to_reach(tg, dims)
    tg["scale"] = np.array(scale)
    tg["stance"] = stance
    return tg


def lower_to_reach(tg: dict[str, np.ndarray], dims: T1Dims) -> None:
    """Lower the pelvis, knee and arm targets (in place) where a pinned sole is out of the T1
    leg's reach ``REACH`` from its hip (a human standing taller than the T1's legs allow, heel
    rises the T1 foot cannot make): by the height that brings the hip within reach, weighted by
    the pin, smoothed over ``CLEAR_SMOOTH`` frames, at most ``LOWER_MAX``."""
    R = REACH * dims.hip_to_sole
    need = np.zeros(tg["pelvis"].shape[0])
    for sign, s in ((1.0, "l"), (-1.0, "r")):
        hip = tg["pelvis"] + np.einsum("tij,j->ti", tg["pelvis_R"], [0.0, sign * dims.hip_half_width, 0.0])
        d = hip - tg[f"{s}_sole"]
        reach_z = np.sqrt(np.maximum(R**2 - (d[:, :2] ** 2).sum(axis=1), 0.0))
        need = np.maximum(need, tg[f"{s}_pin"] * np.clip(d[:, 2] - reach_z, 0.0, LOWER_MAX))
    dz = smooth(need, CLEAR_SMOOTH)
    for key in ("pelvis", "l_knee", "r_knee", "l_elbow", "r_elbow", "l_hand", "r_hand"):
        tg[key] = tg[key] - np.c_[np.zeros((dz.shape[0], 2)), dz]
    tg["lowered"] = dz
