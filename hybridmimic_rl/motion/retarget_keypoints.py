"""Human keypoints of a CMU-style BVH for the retargeter: FK, units and axes, tracking-glitch
repair, floor, heading alignment, resampling, and the human's whole-body CoM.

* :func:`raw_keypoints`: joint positions (metres, Z-up, capture frame) of the action frames (the
  converter's T-pose frame 0 dropped) at the BVH rate;
* :func:`repair_glitches`: jumps of the root (position, rotation) and of the ankles within one
  frame (:mod:`.glitch`) are found and removed: a root jump moves the whole skeleton, so every
  keypoint gets the root's correction; a foot jump moves that foot's keypoints;
* :func:`human_keypoints`: heights above the floor (rolling minimum of the lowest foot point),
  rotated so the subject starts at the origin facing +x, resampled on the robot clock;
* :func:`human_com`: segment-mass CoM (de Leva 1996 mass fractions).
"""

from __future__ import annotations

import numpy as np

from .bvh import BVHMotion, forward_kinematics
from .glitch import FOOT_POSITION, Glitch, find_jumps, pose_glitches, repair_rotation, repair_translation
from .resample import check_frame_count
from .retarget_checks import RetargetInputError, check_on_ground, check_upright

BVH_TO_M = 0.056444  # CMU/cgspeed units -> metres (see /work/shared/mocap/cmu/README.md)
AXES = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # p_mj = AXES @ p_bvh
GROUND_WINDOW = 0.6  # s, half-width of the rolling-minimum floor estimate
FOOT_KEYS = ("l_ankle", "r_ankle", "l_toe", "r_toe", "l_toe_end", "r_toe_end")
HUMAN = {
    "hips": "Hips", "l_hip": "LeftUpLeg", "r_hip": "RightUpLeg", "l_knee": "LeftLeg", "r_knee": "RightLeg",
    "l_ankle": "LeftFoot", "r_ankle": "RightFoot", "l_toe": "LeftToeBase", "r_toe": "RightToeBase",
    "spine": "Spine", "neck": "Neck1", "l_shoulder": "LeftArm", "r_shoulder": "RightArm",
    "l_elbow": "LeftForeArm", "r_elbow": "RightForeArm", "l_hand": "LeftHand", "r_hand": "RightHand",
}
# (segment, mass fraction, proximal key, distal key, CoM position along the segment) - de Leva 1996
SEGMENTS = (
    ("thigh", 0.1416, "hip", "knee", 0.41), ("shank", 0.0433, "knee", "ankle", 0.44),
    ("foot", 0.0137, "ankle", "toe", 0.5), ("upper_arm", 0.0271, "shoulder", "elbow", 0.58),
    ("forearm_hand", 0.0223, "elbow", "hand", 0.6),
)
TRUNK_MASS, HEAD_MASS = 0.4346, 0.0694  # hips -> neck at 0.5; head above the neck


def raw_keypoints(motion: BVHMotion) -> dict[str, np.ndarray]:
    """Keypoints ``name -> (F, 3)`` of the action frames at the BVH rate (metres, Z-up, capture
    frame). ``*_foot_left`` entries are unit directions (the foot's local X axis: the subject's
    left in the T-pose; it gives the foot heading even when the foot is pitched steeply at
    toe-off)."""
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


def frame_from_axes(left: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(T,3,3)`` with columns (forward, left, up) from approximate left/up."""
    up = up / np.linalg.norm(up, axis=-1, keepdims=True)
    fwd = np.cross(left, up)
    fwd /= np.linalg.norm(fwd, axis=-1, keepdims=True)
    left = np.cross(up, fwd)
    return np.stack([fwd, left, up], axis=-1)


def pelvis_frame(kp: dict[str, np.ndarray]) -> np.ndarray:
    """``(T, 3, 3)`` pelvis orientation of the keypoints: left = left hip - right hip, up = spine -
    hips (what the retargeter's pelvis target follows)."""
    return frame_from_axes(kp["l_hip"] - kp["r_hip"], kp["spine"] - kp["hips"])


def repair_glitches(kp: dict[str, np.ndarray], fps: float) -> tuple[dict[str, np.ndarray], list[Glitch]]:
    """Keypoints with the root and ankle jumps removed (module docstring), and the jumps found
    (``frame``: index of the action frame before the jump). The root is the hips keypoint and the
    pelvis frame of :func:`pelvis_frame` (not the BVH root channels: a solver may flip those
    while the skeleton's world pose stays continuous)."""
    hips, root = kp["hips"], pelvis_frame(kp)
    root_jumps = pose_glitches(fps, hips, root, {})
    pos_frames = [g.frame for g in root_jumps if g.what == "root position"]
    rot_frames = [g.frame for g in root_jumps if g.what == "root rotation"]
    new_hips = repair_translation(hips, pos_frames)
    C = np.einsum("tij,tkj->tik", repair_rotation(root, rot_frames), root)  # R'_t R_t^T
    out = {}
    for k, v in kp.items():
        out[k] = np.einsum("tij,tj->ti", C, v) if k.endswith("_foot_left") else \
            np.einsum("tij,tj->ti", C, v - hips) + new_hips
    found = list(root_jumps)
    for side, name in (("l", "left foot"), ("r", "right foot")):
        ankle = out[f"{side}_ankle"]
        jumps = find_jumps(np.diff(ankle, axis=0), FOOT_POSITION.at(fps), f"{name} position")
        if jumps:
            shift = repair_translation(ankle, [g.frame for g in jumps]) - ankle
            for key in ("ankle", "toe", "toe_end"):
                out[f"{side}_{key}"] = out[f"{side}_{key}"] + shift
            found += jumps
    return out, sorted(found, key=lambda g: (g.frame, g.what))


def frame_window(start: float, end: float, fps: float, frames: int) -> tuple[int, int]:
    """First and last action frame (0 = BVH frame 1) the window ``[start, end]`` s interpolates
    from, with 0.01 frame of slack for the rounded Frame Time (CMU's .0083333 s drifts 0.002
    frames over 5 s)."""
    k0 = int(np.floor(start * fps + 0.01))
    return k0, max(k0, min(frames - 1, int(np.ceil(end * fps - 0.01))))


def rolling_min(x: np.ndarray, fps: float, window: float = GROUND_WINDOW) -> np.ndarray:
    """Minimum of ``x (T,)`` over ``±window`` seconds (edges repeated)."""
    n = max(1, int(round(window * fps)))
    pad = np.r_[np.full(n, x[0]), x, np.full(n, x[-1])]
    return np.array([pad[k : k + 2 * n + 1].min() for k in range(x.shape[0])])


def ground_height(lowest: np.ndarray, fps: float) -> np.ndarray:
    """Floor height per frame ``(T,)`` under the subject: the rolling minimum (``GROUND_WINDOW``)
    of the lowest foot keypoint, smoothed by a moving average of half that window. Follows a
    slowly drifting or sloped capture floor; assumes a foot touches it in every window."""
    rolled = rolling_min(lowest, fps)
    m = max(1, int(round(GROUND_WINDOW * fps)) // 2)
    pad = np.r_[np.full(m, rolled[0]), rolled, np.full(m, rolled[-1])]
    return np.convolve(pad, np.ones(2 * m + 1) / (2 * m + 1), mode="valid")


def human_keypoints(path: str, raw: dict[str, np.ndarray], src_fps: float, fps: float, start: float,
                    end: float, time_factor: float = 1.0) -> tuple[dict[str, np.ndarray], float]:
    """Keypoints ``name -> (T, 3)`` of the action ``[start, end]`` (seconds, BVH frame 1 = 0) of
    ``raw`` (:func:`raw_keypoints`, at ``src_fps``): heights above the floor, rotated so the
    subject starts at the origin facing +x, sampled at ``fps`` on the robot's clock
    ``t' = (t - start) * time_factor``. Returns them and the output duration ``T / fps``.
    Refuses (:class:`RetargetInputError`) an actor upside down or off the ground, and a frame
    count above ``MAX_FRAMES`` (checked before interpolating)."""
    F = raw["hips"].shape[0]
    t_src = np.arange(F) / src_fps
    k0, k1 = frame_window(start, end, src_fps, F)
    used = np.arange(k0, k1 + 1)
    check_upright(path, raw["hips"][used], raw["neck"][used], 1 + int(used[0]))
    feet = np.stack([raw[k][:, 2] for k in FOOT_KEYS]).min(axis=0)
    ground = ground_height(feet, src_fps)
    check_on_ground(path, feet[used], ground[used])
    n_out = check_frame_count((end - start) * time_factor, fps, f"{path}: retarget")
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


def human_com(kp: dict[str, np.ndarray]) -> np.ndarray:
    """``(T, 3)`` whole-body CoM of the keypoints: trunk (hips to neck, at its middle), head (half
    the spine-to-neck length above the neck) and the limb segments of ``SEGMENTS``."""
    total = TRUNK_MASS * 0.5 * (kp["hips"] + kp["neck"])
    total = total + HEAD_MASS * (kp["neck"] + 0.5 * (kp["neck"] - kp["spine"]))
    mass = TRUNK_MASS + HEAD_MASS
    for _, frac, prox, dist, at in SEGMENTS:
        for s in "lr":
            p, d = kp[f"{s}_{prox}"], kp[f"{s}_{dist}"]
            total = total + frac * (p + at * (d - p))
            mass += frac
    return total / mass
