"""Retarget CMU-style BVH motion capture to the T1.

Library module (no command line here; it imports no CLI module). The command line is
:mod:`.retarget_cli`::

    python -m hybridmimic_rl.motion.retarget_cli in.bvh out.npz [--fps 50] [--start S] [--end S]
    python -m hybridmimic_rl.motion.retarget_cli DIR_IN DIR_OUT      (batch)

Pipeline (each step a small function below; input checks in :mod:`.retarget_checks`):

1. parse + FK of the BVH (:mod:`.bvh`), drop frame 0 (the converter's T-pose), units x 0.056444
   -> metres, Y-up -> Z-up (``x = Z_bvh`` forward, ``y = X_bvh`` left, ``z = Y_bvh`` up), keep
   the trim window ``[start, end]``, rotate about z so the subject starts facing +x at the origin,
   resample keypoints to ``--fps`` on the robot clock (human timing, or Froude ``t' = t sqrt(s)``:
   :mod:`.retarget_timing`);
2. ground: the floor height under the subject is a rolling minimum of the lowest foot keypoint
   (capture floors drift/slope by several cm over a clip); heights are taken above it;
3. scaling by leg length: ``s = T1 hip-to-sole length / human hip-to-ankle-to-floor length``;
   legs and arms are retargeted *relative to the T1 hips and shoulders* (limb vectors scaled by
   ``s``), so the T1's wider hips keep their width;
4. foot contacts from the human feet (low and slow); during a stance the sole target is pinned
   (xy fixed at the stance mean, z = 0, foot flat at the stance heading) - foot-skate clean-up;
   stance/swing targets are blended over a few frames; a second IK pass also pins the frames the
   clip's own contact labeller (foot low and slow) marks as stance;
5. whole-body IK with mink (pelvis pose, trunk orientation, soles, knees, elbows, hands, posture),
   joint limits as hard constraints, foot geoms kept above the floor;
6. ground alignment (lowest foot point of the clip on z = 0), then
   ``clip_from_trajectory`` + ``save_clip``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from hybridmimic_rl.math.quat_np import matrix_to_quat
from hybridmimic_rl.motion.bvh import BVHMotion, forward_kinematics, parse_bvh
from hybridmimic_rl.motion.ik import FrameSpec, IKConfig, WholeBodyIK
from hybridmimic_rl.motion.resample import check_frame_count, check_rate
from hybridmimic_rl.motion.retarget_checks import (
    RetargetInputError,
    check_on_ground,
    check_skeleton,
    check_source_rate,
    check_trim,
    check_upright,
)
from hybridmimic_rl.motion.retarget_timing import check_time_scale, human_flight, time_factor_for
from hybridmimic_rl.motion.synth.plan import posture_costs
from robots.t1.constants import DEFAULT_QPOS, T1_XML

BVH_TO_M = 0.056444  # CMU/cgspeed units -> metres (see /work/shared/mocap/cmu/README.md)
AXES = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # p_mj = AXES @ p_bvh
CONTACT_HEIGHT = 0.03  # m (after scaling) above the stance reference height
CONTACT_SPEED = 0.25  # m/s (after scaling), horizontal ankle speed
MIN_STANCE = 3  # frames
TOE_EDGE = 0.1115  # m, foot-box half length (sole site to toe/heel edge)
GROUND_WINDOW = 0.6  # s, half-width of the rolling-minimum floor estimate
BLEND = 4  # frames over which stance pinning fades in/out
FOOT_KEYS = ("l_ankle", "r_ankle", "l_toe", "r_toe", "l_toe_end", "r_toe_end")
HUMAN = {
    "hips": "Hips", "l_hip": "LeftUpLeg", "r_hip": "RightUpLeg", "l_knee": "LeftLeg", "r_knee": "RightLeg",
    "l_ankle": "LeftFoot", "r_ankle": "RightFoot", "l_toe": "LeftToeBase", "r_toe": "RightToeBase",
    "spine": "Spine", "neck": "Neck1", "l_shoulder": "LeftArm", "r_shoulder": "RightArm",
    "l_elbow": "LeftForeArm", "r_elbow": "RightForeArm", "l_hand": "LeftHand", "r_hand": "RightHand",
}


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


def raw_keypoints(motion: BVHMotion) -> dict[str, np.ndarray]:
    """Keypoints ``name -> (F, 3)`` of the action frames (the T-pose frame 0 dropped) at the BVH
    rate: metres, Z-up, capture frame (not heading-aligned, floor not removed). ``*_foot_left``
    entries are unit directions (the foot's local X axis: the subject's left in the T-pose; it
    gives the foot heading even when the foot is pitched steeply at toe-off)."""
    pos, rot, ends = forward_kinematics(motion)
    pos, rot, ends = pos[1:], rot[1:], ends[1:]  # frame 0 is the T-pose
    if pos.shape[0] < 2:
        raise RetargetInputError(f"{motion.path}: needs at least 2 action frames after the T-pose")
    kp = {k: (pos[:, motion.index(v)] @ AXES.T) * BVH_TO_M for k, v in HUMAN.items()}
    for side, toe in (("l", "l_toe"), ("r", "r_toe")):
        kp[f"{side}_toe_end"] = (ends[:, motion.index(HUMAN[toe])] @ AXES.T) * BVH_TO_M
    for side, ankle in (("l", "l_ankle"), ("r", "r_ankle")):
        kp[f"{side}_foot_left"] = rot[:, motion.index(HUMAN[ankle]), :, 0] @ AXES.T
    return kp


def human_keypoints(
    motion: BVHMotion, fps: float, start: float = 0.0, end: float | None = None, time_factor: float = 1.0
) -> tuple[dict[str, np.ndarray], float]:
    """Keypoints ``name -> (T, 3)`` of the action ``[start, end]`` (seconds, BVH frame 1 = 0),
    heights above the floor, rotated so the subject starts at the origin facing +x, sampled at
    ``fps`` on the robot's clock ``t' = (t - start) * time_factor``. Returns them and the output
    duration ``T / fps``. Refuses (:class:`RetargetInputError`) an actor upside down or off the
    ground, and a frame count above ``MAX_FRAMES`` (checked before interpolating)."""
    raw = raw_keypoints(motion)
    F = raw["hips"].shape[0]
    t_src = np.arange(F) / motion.fps
    end = t_src[-1] if end is None else end
    k0, k1 = frame_window(start, end, motion.fps, F)
    used = np.arange(k0, k1 + 1)
    check_upright(motion.path, raw["hips"][used], raw["neck"][used], 1 + int(used[0]))
    feet = np.stack([raw[k][:, 2] for k in FOOT_KEYS]).min(axis=0)
    ground = ground_height(feet, motion.fps)
    check_on_ground(motion.path, feet[used], ground[used])
    n_out = check_frame_count((end - start) * time_factor, fps, f"{motion.path}: retarget")
    t_q = start + np.arange(n_out) / (fps * time_factor)
    i0 = int(used[0])
    left = raw["l_hip"][i0] - raw["r_hip"][i0]
    fwd = np.cross(left, [0.0, 0.0, 1.0])
    yaw = np.arctan2(fwd[1], fwd[0])
    c, s = np.cos(-yaw), np.sin(-yaw)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    origin = np.r_[raw["hips"][i0, :2], 0.0]
    out = {}
    for k, v in raw.items():
        direction = k.endswith("_foot_left")
        v = (v if direction else v - origin) @ Rz.T
        if not direction:
            v = v - np.c_[np.zeros((F, 2)), ground]
        out[k] = np.stack([np.interp(t_q, t_src, v[:, i]) for i in range(3)], axis=1)
    return out, n_out / fps


def frame_window(start: float, end: float, fps: float, frames: int) -> tuple[int, int]:
    """First and last action frame (0 = BVH frame 1) the window ``[start, end]`` s interpolates
    from, with 0.01 frame of slack for the rounded Frame Time (CMU's .0083333 s drifts 0.002
    frames over 5 s)."""
    k0 = int(np.floor(start * fps + 0.01))
    return k0, max(k0, min(frames - 1, int(np.ceil(end * fps - 0.01))))


def leg_scale(kp: dict[str, np.ndarray], dims: T1Dims) -> float:
    """Spatial scale ``s = T1 hip-to-sole length / human hip-to-knee-to-ankle length + ankle height``."""
    thigh = np.linalg.norm(kp["l_hip"] - kp["l_knee"], axis=1)
    shank = np.linalg.norm(kp["l_knee"] - kp["l_ankle"], axis=1)
    return float(dims.hip_to_sole / (np.median(thigh + shank) + np.percentile(kp["l_ankle"][:, 2], 5)))


def ground_height(lowest: np.ndarray, fps: float) -> np.ndarray:
    """Floor height per frame ``(T,)`` under the subject: the rolling minimum (``GROUND_WINDOW``)
    of the lowest foot keypoint, smoothed by a moving average of half that window. Follows a
    slowly drifting or sloped capture floor; assumes a foot touches it in every window."""
    n = max(1, int(round(GROUND_WINDOW * fps)))
    pad = np.r_[np.full(n, lowest[0]), lowest, np.full(n, lowest[-1])]
    rolled = np.array([pad[k : k + 2 * n + 1].min() for k in range(lowest.shape[0])])
    m = max(1, n // 2)
    pad = np.r_[np.full(m, rolled[0]), rolled, np.full(m, rolled[-1])]
    return np.convolve(pad, np.ones(2 * m + 1) / (2 * m + 1), mode="valid")


def frame_from_axes(left: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(T,3,3)`` with columns (forward, left, up) from approximate left/up."""
    up = up / np.linalg.norm(up, axis=-1, keepdims=True)
    fwd = np.cross(left, up)
    fwd /= np.linalg.norm(fwd, axis=-1, keepdims=True)
    left = np.cross(up, fwd)
    return np.stack([fwd, left, up], axis=-1)


def stance_labels(kp: dict[str, np.ndarray], fps: float) -> np.ndarray:
    """``(T,2)`` bool human foot contacts: ankle or toe low (above its stance level) and slow."""
    T = kp["hips"].shape[0]
    out = np.zeros((T, 2), dtype=bool)
    for i, s in enumerate("lr"):
        ankle, toe = kp[f"{s}_ankle"], kp[f"{s}_toe"]
        h = np.minimum(ankle[:, 2] - np.percentile(ankle[:, 2], 5), toe[:, 2] - np.percentile(toe[:, 2], 5))
        v = np.linalg.norm(np.gradient(ankle[:, :2], 1.0 / fps, axis=0), axis=1)
        c = (h < CONTACT_HEIGHT) & (v < CONTACT_SPEED)
        if T > 2:  # one-sided speed at the clip ends: take the neighbour's label
            c[0], c[-1] = c[1], c[-2]
        out[:, i] = _drop_short(c, MIN_STANCE)
    return out


def _drop_short(c: np.ndarray, n: int) -> np.ndarray:
    c = c.copy()
    edges = np.flatnonzero(np.diff(np.r_[0, c.astype(np.int8), 0]))
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        if b - a < n:
            c[a:b] = False
    return c


def build_targets(kp: dict[str, np.ndarray], fps: float, dims: T1Dims, contact: np.ndarray | None = None,
                  scale: float | None = None):
    """Per-frame IK targets and the contact labels used for pinning (human ones by default);
    ``scale``: the spatial scale (default :func:`leg_scale` of ``kp``)."""
    s_leg = leg_scale(kp, dims) if scale is None else scale
    arm_h = np.median(np.linalg.norm(kp["l_shoulder"] - kp["l_elbow"], axis=1))
    fore_h = np.median(np.linalg.norm(kp["l_elbow"] - kp["l_hand"], axis=1))
    hip_c = 0.5 * (kp["l_hip"] + kp["r_hip"])
    R_pelvis = frame_from_axes(kp["l_hip"] - kp["r_hip"], kp["spine"] - kp["hips"])
    R_trunk = frame_from_axes(kp["l_shoulder"] - kp["r_shoulder"], kp["neck"] - kp["spine"])
    pelvis = hip_c * s_leg
    tg: dict[str, np.ndarray] = {"pelvis": pelvis, "pelvis_R": R_pelvis, "trunk_R": R_trunk}
    trunk_pos = pelvis - np.einsum("tij,j->ti", R_trunk, dims.waist_in_trunk)
    contact = stance_labels(kp, fps) if contact is None else contact
    for i, s in enumerate("lr"):
        sign = 1.0 if s == "l" else -1.0
        hip_t1 = pelvis + np.einsum("tij,j->ti", R_pelvis, [0.0, sign * dims.hip_half_width, 0.0])
        tg[f"{s}_knee"] = hip_t1 + s_leg * (kp[f"{s}_knee"] - kp[f"{s}_hip"])
        ankle = hip_t1 + s_leg * (kp[f"{s}_ankle"] - kp[f"{s}_hip"])
        foot_v = kp[f"{s}_toe"] - kp[f"{s}_ankle"]
        fwd = np.cross(kp[f"{s}_foot_left"], [0.0, 0.0, 1.0])
        yaw = np.arctan2(fwd[:, 1], fwd[:, 0])
        along = np.einsum("ti,ti->t", foot_v[:, :2], fwd[:, :2] / np.linalg.norm(fwd[:, :2], axis=1)[:, None])
        pitch = np.arctan2(-foot_v[:, 2], along)
        st = contact[:, i]
        pitch = pitch - (np.median(pitch[st]) if st.any() else np.median(pitch))
        ref_h = np.percentile(ankle[:, 2], 5)
        sole = np.column_stack([ankle[:, :2], np.maximum(ankle[:, 2] - ref_h, 0.0)])
        pinned_sole, pinned_yaw = sole.copy(), yaw.copy()
        edges = np.flatnonzero(np.diff(np.r_[0, st.astype(np.int8), 0]))
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            pinned_sole[a:b, :2] = sole[a:b, :2].mean(axis=0)
            pinned_sole[a:b, 2] = 0.0
            pinned_yaw[a:b] = np.arctan2(np.sin(yaw[a:b]).mean(), np.cos(yaw[a:b]).mean())
        w = np.convolve(np.r_[np.full(BLEND, st[0]), st, np.full(BLEND, st[-1])].astype(float),
                        np.ones(2 * BLEND + 1) / (2 * BLEND + 1), mode="valid")
        w = np.where(st, 1.0, w)  # fully pinned inside every stance, blended outside
        tg[f"{s}_sole"] = w[:, None] * pinned_sole + (1 - w[:, None]) * sole
        tg[f"{s}_yaw"] = np.unwrap(np.where(w > 0.5, pinned_yaw, yaw))
        tg[f"{s}_pitch"] = (1 - w) * pitch
        # keep the pitched foot box above the floor: its toe/heel edge sits TOE_EDGE from the sole
        tg[f"{s}_sole"][:, 2] = np.maximum(tg[f"{s}_sole"][:, 2], TOE_EDGE * np.abs(np.sin(tg[f"{s}_pitch"])))
        sh_t1 = trunk_pos + np.einsum("tij,j->ti", R_trunk, dims.shoulder_in_trunk[i])
        up_dir = kp[f"{s}_elbow"] - kp[f"{s}_shoulder"]
        tg[f"{s}_elbow"] = sh_t1 + up_dir * (dims.upper_arm / arm_h)
        tg[f"{s}_hand"] = tg[f"{s}_elbow"] + (kp[f"{s}_hand"] - kp[f"{s}_elbow"]) * (dims.forearm / fore_h)
    tg["scale"] = np.array(s_leg)
    return tg, contact


IK_FRAMES = {
    "pelvis": FrameSpec("Waist", "body", 50.0, 10.0),
    "trunk": FrameSpec("Trunk", "body", 0.0, 5.0),
    "lf": FrameSpec("left_sole", "site", 200.0, 30.0),
    "rf": FrameSpec("right_sole", "site", 200.0, 30.0),
    "lk": FrameSpec("Shank_Left", "body", 10.0, 0.0),
    "rk": FrameSpec("Shank_Right", "body", 10.0, 0.0),
    "le": FrameSpec("left_hand_link", "body", 3.0, 0.0),
    "re": FrameSpec("right_hand_link", "body", 3.0, 0.0),
    "lh": FrameSpec("left_hand", "site", 3.0, 0.0),
    "rh": FrameSpec("right_hand", "site", 3.0, 0.0),
}


def solve(tg: dict[str, np.ndarray], iters: int = 8) -> np.ndarray:
    """Frame-by-frame IK of the targets; returns ``qpos (T, nq)``."""
    from hybridmimic_rl.motion.synth.plan import yaw_pitch_quat

    cfg = IKConfig(frames=IK_FRAMES, posture_cost=posture_costs(), smooth_cost=0.1,
                   floor_geoms=("left_foot", "right_foot"), iters=iters)
    q0 = DEFAULT_QPOS.copy()
    q0[:3] = tg["pelvis"][0] + np.array([-0.0625, 0.0, 0.1155])
    ik = WholeBodyIK(cfg, q0=q0)
    T = tg["pelvis"].shape[0]
    qp, qt = matrix_to_quat(tg["pelvis_R"]), matrix_to_quat(tg["trunk_R"])
    lq = yaw_pitch_quat(tg["l_yaw"], tg["l_pitch"])
    rq = yaw_pitch_quat(tg["r_yaw"], tg["r_pitch"])
    out = np.empty((T, ik.model.nq))
    for k in range(T):
        targets = {
            "pelvis": (tg["pelvis"][k], qp[k]), "trunk": (np.zeros(3), qt[k]),
            "lf": (tg["l_sole"][k], lq[k]), "rf": (tg["r_sole"][k], rq[k]),
            "lk": (tg["l_knee"][k], None), "rk": (tg["r_knee"][k], None),
            "le": (tg["l_elbow"][k], None), "re": (tg["r_elbow"][k], None),
            "lh": (tg["l_hand"][k], None), "rh": (tg["r_hand"][k], None),
        }
        if k == 0:  # converge the first frame, then again with the temporal prior at that solution
            ik.solve_frame(targets, iters=200)
        out[k] = ik.solve_frame(targets, iters=200 if k == 0 else iters)
    return out


def ground_align(qpos: np.ndarray) -> np.ndarray:
    """Shift the clip vertically so its lowest foot-box point is at z = 0."""
    from hybridmimic_rl.motion.quality import kinematics

    kin = kinematics(qpos)
    feet = [kin.geom_names.index(g) for g in ("left_foot", "right_foot")]
    out = qpos.copy()
    out[:, 2] -= kin.geom_low[:, feet].min()
    return out


def retarget_bvh(
    source: str | Path | BVHMotion,
    fps: float = 50.0,
    start: float | None = None,
    end: float | None = None,
    time_scale: str = "auto",
):
    """BVH file (or parsed motion) -> ``(MotionClip, human contact labels (T,2))``.

    ``start``/``end``: the action window in seconds of the BVH (frame 1 = 0 s), default the whole
    clip; ``time_scale``: ``auto`` | ``froude`` | ``none`` (:func:`time_factor_for`). Bad input
    (rate, skeleton, window, pose) raises :class:`RetargetInputError` before the IK runs.
    """
    from hybridmimic_rl.motion.clip import clip_from_trajectory
    from robots.t1.constants import JOINT_NAMES

    fps = check_rate(fps, "fps")
    check_time_scale(time_scale)
    motion = source if isinstance(source, BVHMotion) else parse_bvh(source)
    check_skeleton(motion, HUMAN, (HUMAN["l_toe"], HUMAN["r_toe"]))
    src_fps = check_source_rate(motion)
    t0, t1 = check_trim(motion.path, (motion.frames.shape[0] - 2) / src_fps, start, end)
    dims = t1_dims()
    kp, _ = human_keypoints(motion, fps, t0, t1)
    scale = leg_scale(kp, dims)
    flight = human_flight(kp, fps)
    factor = time_factor_for(time_scale, scale, flight)
    if factor != 1.0:
        kp, _ = human_keypoints(motion, fps, t0, t1, factor)
    tg, contact = build_targets(kp, fps, dims, scale=scale)
    qpos = ground_align(solve(tg))
    # second pass: also pin the frames that the clip's own labeller calls stance (foot low and slow)
    first = clip_from_trajectory(qpos[:, :3], qpos[:, 3:7], qpos[:, 7:], fps, JOINT_NAMES, {})
    union = contact | (first.contact > 0.5)
    contact = np.stack([_drop_short(union[:, i], MIN_STANCE) for i in range(2)], axis=1)
    tg, contact = build_targets(kp, fps, dims, contact, scale)
    qpos = ground_align(solve(tg))
    k0, k1 = frame_window(t0, t1, src_fps, motion.frames.shape[0] - 1)
    meta = {"source": motion.path, "generator": "retarget", "scale": float(tg["scale"]), "fps": fps,
            "source_fps": src_fps, "bvh_frames": [1 + k0, 1 + k1],
            "trim_s": [t0, t1], "time_scale": time_scale, "time_factor": factor,
            "human_flight_s": float(flight.sum() / fps),
            "note": "CMU mocap, mocap.cs.cmu.edu (NSF EIA-0196217)"}
    clip = clip_from_trajectory(qpos[:, :3], qpos[:, 3:7], qpos[:, 7:], fps, JOINT_NAMES, meta)
    return clip, contact
