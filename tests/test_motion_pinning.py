"""Stance-foot pinning: the retargeted foot stays where it landed even when the captured foot
slides; without the pin it slides with the human. The human foot of CMU 76_11 (backward steps,
data/mocap/cmu excerpt) is made to slide 15 cm/s during its longest stance."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hybridmimic_rl.motion import quality as Q
from hybridmimic_rl.motion.bvh import parse_bvh
from hybridmimic_rl.motion.retarget_contacts import contact_schedule, stance_labels
from hybridmimic_rl.motion.retarget_keypoints import human_keypoints, raw_keypoints
from hybridmimic_rl.motion.retarget_solve import ground_align, solve
from hybridmimic_rl.motion.retarget_targets import TOE_EDGE, build_targets, leg_scale, t1_dims

FPS = 50.0
SLIDE = 0.15  # m/s of the human foot (before scaling)


@pytest.fixture(scope="module")
def sliding():
    """Keypoints of 76_11 at 50 fps with the left foot sliding forward (+x) at ``SLIDE`` during its
    longest stance (and staying shifted after it), and that stance ``[a, b)``."""
    m = parse_bvh(Path(__file__).resolve().parents[1] / "data" / "mocap" / "cmu" / "76_11_excerpt.bvh")
    kp, _ = human_keypoints(m.path, raw_keypoints(m), m.fps, FPS, 0.0, (m.frames.shape[0] - 2) / m.fps)
    st = stance_labels(kp, FPS)
    a, b = max(Q.stance_intervals(st[:, 0]), key=lambda r: r[1] - r[0])
    shift = np.clip(np.arange(kp["hips"].shape[0]) - a, 0, b - a) / FPS * SLIDE
    for key in ("l_ankle", "l_toe", "l_toe_end"):
        kp[key] = kp[key] + np.c_[shift, np.zeros((shift.size, 2))]
    return kp, (a, b)


def robot(kp, stance):
    dims = t1_dims()
    tg = build_targets(kp, FPS, dims, stance, leg_scale(kp, dims))
    return ground_align(solve(tg), stance), tg


def test_stance_foot_stays_pinned_while_the_human_foot_slides(sliding):
    kp, (a, b) = sliding
    assert b - a >= 20  # a long stance: 0.4 s or more
    stance, flight = contact_schedule(kp, FPS, np.zeros(kp["hips"].shape[0], dtype=bool))
    assert stance[a:b, 0].all() and not flight.any()  # 15 cm/s is still slow enough to be a stance
    q, tg = robot(kp, stance)
    # the pinned toe edge (the foot is flat or rolls about it) ignores the slide: it stays put, on the floor
    y, p = tg["l_yaw"][a:b], tg["l_pitch"][a:b]
    axis = np.stack([np.cos(p) * np.cos(y), np.cos(p) * np.sin(y), -np.sin(p)], 1)  # the foot's forward axis
    toe = tg["l_sole"][a:b] + TOE_EDGE * axis
    np.testing.assert_allclose(toe, np.tile([*toe[0, :2], 0.0], (b - a, 1)), atol=1e-12)
    kin = Q.kinematics(q)
    pinned = Q.skate_speeds(kin, stance, FPS)[a : b - 1, 0]
    assert np.nanmax(pinned) < 0.01  # after: below 1 cm/s (the human's slides at ~10 cm/s scaled)
    assert Q.gate_skate(kin, stance, FPS).passed and Q.gate_hover(kin, stance).passed
    # before (no pinning: the same IK without a contact schedule): the foot slides with the human,
    # faster than the scaled slide (it also follows the human foot's own roll) and fails the gate
    q0, _ = robot(kp, np.zeros_like(stance))
    kin0 = Q.kinematics(q0)
    free = Q.skate_speeds(kin0, stance, FPS)[a + 3 : b - 4, 0]
    assert np.nanmedian(free) > 0.8 * SLIDE * leg_scale(kp, t1_dims()) > 0.08
    assert not Q.gate_skate(kin0, stance, FPS).passed
