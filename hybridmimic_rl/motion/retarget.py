"""Retarget CMU-style BVH motion capture to the T1.

Library module (no command line here; it imports no CLI module). The command line is
:mod:`.retarget_cli`::

    python -m hybridmimic_rl.motion.retarget_cli in.bvh out.npz [--fps 50] [--start S] [--end S]
    python -m hybridmimic_rl.motion.retarget_cli DIR_IN DIR_OUT      (batch)

Pipeline (input checks in :mod:`.retarget_checks`, refused before any heavy work):

1. parse + FK of the BVH (:mod:`.bvh`), keypoints in metres, Z-up, the converter's T-pose frame
   0 dropped; **tracking glitches** (a root or foot that jumps within one frame) found, repaired
   and reported (:func:`~.retarget_keypoints.repair_glitches`);
2. on the human clock: floor, heading alignment, and the **flights**, confirmed by the human CoM
   falling at ``-g`` (:func:`~.retarget_contacts.human_flights`); a clip with a flight gets Froude
   timing ``t' = t sqrt(s)`` (``--time-scale auto``, :mod:`.retarget_timing`);
3. keypoints resampled at ``fps`` on the robot clock; the **contact schedule** from the human feet
   (:func:`~.retarget_contacts.contact_schedule`): no frame without a foot on the floor outside a
   flight;
4. IK targets scaled to the T1, **stance feet pinned** where they landed (:mod:`.retarget_targets`);
5. whole-body IK (:mod:`.retarget_solve`), stance soles weighted 10x, joint limits hard, feet above
   the floor; frames where the root jumps out and back by more than half the glitch limit are
   listed in ``meta["root_spikes"]`` (:func:`~.retarget_solve.spike_frames`);
6. **stance balance** (``balance``, opt-in; off by default; ``scripts/make_mocap.py`` turns it on
   for all seven library clips, docs/MOTIONS.md "Gates of the mocap clips"): the least CoM
   change that puts the ZMP inside the pinned feet's support, the pelvis shifted by the CoM change
   and the legs solved again, the pass the gates judge best kept (:mod:`.retarget_balance`);
7. **ballistic flights**: the CoM made to fall at ``-g`` on every flight frame (:mod:`.retarget_flight`);
8. **the floor only pushes** (``floor_push``, opt-in; ``scripts/make_mocap.py`` turns it on for
   kick_cmu, walk_to_squat_cmu and run_circle_cmu): the least CoM height change that keeps the
   vertical contact force above ``FORCE_MIN`` of the weight off the flights, with the least CoM
   xy change that keeps the ZMP inside the support at that height, and the IK again
   (:mod:`.retarget_vertical`);
9. ground alignment (stance feet on ``z = 0``), ``clip_from_trajectory``; the schedule, the
   flights, the rejected flight candidates and the glitches go into ``meta``.
"""

from __future__ import annotations

from functools import partial
from pathlib import Path

import numpy as np

from .bvh import BVHMotion, parse_bvh
from .clip import MotionClip, clip_from_trajectory
from .glitch import Glitch
from .quality import kinematics, schedule_meta
from .resample import check_rate
from .retarget_balance import balance_stance, blend_flight_com
from .retarget_checks import check_skeleton, check_source_rate, check_trim
from .retarget_contacts import contact_schedule, flight_frames, human_flights
from .retarget_flight import make_flights_ballistic, shifted_targets
from .retarget_keypoints import BVH_TO_M, HUMAN, frame_window, human_keypoints, raw_keypoints, repair_glitches
from .retarget_solve import ground_align, solve, speed_step, spike_frames
from .retarget_targets import build_targets, leg_scale, t1_dims
from .retarget_timing import check_slow, check_time_scale, time_factor_for
from .retarget_vertical import push_com_height

__all__ = ["BVH_TO_M", "HUMAN", "human_keypoints", "leg_scale", "retarget_bvh", "t1_dims"]


def glitch_mask(glitches: list[Glitch], k0: int, n: int) -> np.ndarray:
    """``(n,)`` True on the frames (of a keypoint grid starting at action frame ``k0``) on either
    side of a jump."""
    out = np.zeros(n, dtype=bool)
    for g in glitches:
        out[max(0, g.frame - k0) : max(0, g.frame - k0 + 2)] = True
    return out


def retarget_bvh(
    source: str | Path | BVHMotion,
    fps: float = 50.0,
    start: float | None = None,
    end: float | None = None,
    time_scale: str = "auto",
    balance: bool = False,
    speed_limit: bool = True,
    balance_method: str = "least_shift",
    push: bool = True,
    floor_push: bool = False,
    slow: float = 1.0,
) -> tuple[MotionClip, np.ndarray]:
    """BVH file (or parsed motion) -> ``(MotionClip, contact schedule stance (T,2))``.

    ``start``/``end``: the action window in seconds of the BVH (frame 1 = 0 s), default the whole
    clip; ``time_scale``: ``auto`` | ``froude`` | ``none`` (:func:`time_factor_for`). Bad input
    (rate, skeleton, window, pose) raises :class:`~.retarget_checks.RetargetInputError` before
    the IK runs. ``balance``: the stance balance step (:mod:`.retarget_balance`; off by default);
    ``push``: with it, the CoM height lowered where the floor would pull (:mod:`.retarget_force`);
    ``floor_push``: the finished clip's CoM height changed as little as makes the floor push
    (:mod:`.retarget_vertical`; off by default); ``slow``: a slow-down of the robot clock on top of
    ``time_scale``'s factor (``t' = t * factor * slow``, :func:`~.retarget_timing.check_slow`; 1: none).
    """
    from robots.t1.constants import JOINT_NAMES

    fps = check_rate(fps, "fps")
    check_time_scale(time_scale)
    motion = source if isinstance(source, BVHMotion) else parse_bvh(source)
    check_skeleton(motion, HUMAN, (HUMAN["l_toe"], HUMAN["r_toe"]))
    src_fps = check_source_rate(motion)
    n_action = motion.frames.shape[0] - 1
    t0, t1 = check_trim(motion.path, (n_action - 1) / src_fps, start, end)
    raw, glitches = repair_glitches(raw_keypoints(motion), src_fps)
    k0, k1 = frame_window(t0, t1, src_fps, n_action)
    glitches = [g for g in glitches if k0 - 1 <= g.frame <= k1]
    dims = t1_dims()
    human, _ = human_keypoints(motion.path, raw, src_fps, src_fps, t0, t1)  # the human clock
    flights, rejected = human_flights(human, src_fps, glitch_mask(glitches, k0, human["hips"].shape[0]))
    scale = leg_scale(human, dims)
    factor = time_factor_for(time_scale, scale, bool(flights)) * check_slow(slow)
    kp, _ = human_keypoints(motion.path, raw, src_fps, fps, t0, t1, factor)
    T = kp["hips"].shape[0]
    stance, flight = contact_schedule(kp, fps, flight_frames(flights, T, fps, factor))
    tg = build_targets(kp, fps, dims, stance, scale, flat_single=balance)
    solve_ = partial(solve, max_step=speed_step(fps) if speed_limit else None)
    qpos = solve_(tg)
    shift, com = np.zeros((T, 3)), None
    if balance:
        def finish(q: np.ndarray, targets: dict[str, np.ndarray], target: np.ndarray) -> np.ndarray:
            """A balance pass as it leaves the retargeter: with its flights made ballistic."""
            c = blend_flight_com(target, kinematics(q).com, flight)
            return make_flights_ballistic(q, targets, flight, fps, solve_, com=c)[0]

        q0 = qpos
        qpos, tg, com = balance_stance(qpos, tg, stance, flight, fps, solve_, method=balance_method,
                                       finish=finish if flight.any() else None, push=push)
        shift = qpos[:, :3] - q0[:, :3]
        com = blend_flight_com(com, kinematics(qpos).com, flight)
    qpos, delta = make_flights_ballistic(qpos, tg, flight, fps, solve_, com=com)
    lift = np.zeros(T)
    if floor_push:  # the targets of the last IK pass: the flight edit's, if it ran one
        last = shifted_targets(tg, delta, flight) if np.any(delta) else tg
        qpos, lift = push_com_height(qpos, last, stance, flight, fps, solve_)
    spikes = spike_frames(qpos, fps)
    qpos = ground_align(qpos, stance)
    meta = {"source": motion.path, "generator": "retarget", "scale": scale, "fps": fps,
            "source_fps": src_fps, "bvh_frames": [1 + k0, 1 + k1], "bvh_frames_total": n_action,
            "trim_s": [t0, t1], "time_scale": time_scale, "slow": float(slow), "time_factor": factor,
            "human_flight_s": float(sum(f["s"][1] - f["s"][0] for f in flights)),
            "flights": flights, "rejected_flights": rejected,
            "glitches": [{**g.as_dict(first_frame=1), "text": g.describe(first_frame=1)} for g in glitches],
            "com_flight_correction_m": float(np.abs(delta).max()), "root_spikes": spikes,
            "balance": bool(balance), "pushing_height": bool(balance and push),
            "speed_limit": bool(speed_limit), "floor_push": bool(floor_push),
            "floor_push_height_change_m": float(np.abs(lift).max()),
            "balance_root_shift_m": float(np.linalg.norm(shift[:, :2], axis=1).max()),
            "contact_schedule": schedule_meta(stance, flight, fps)}
    clip = clip_from_trajectory(qpos[:, :3], qpos[:, 3:7], qpos[:, 7:], fps, JOINT_NAMES, meta)
    return clip, stance
