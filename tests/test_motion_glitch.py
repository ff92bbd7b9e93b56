"""Tracking glitches (a root or a foot that jumps within one frame): found on hand-made signals with
known jumps, repaired exactly, found in a real CMU capture (139_06, data/mocap/cmu excerpt), and a
hand-made glitch that looks like a ballistic flight is reported as a glitch, not taken for a
flight, and does not set the clip's clock."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hybridmimic_rl.motion import quality as Q
from hybridmimic_rl.motion.bvh import parse_bvh
from hybridmimic_rl.motion.glitch import (
    ROOT_POSITION,
    find_jumps,
    pose_glitches,
    repair_rotation,
    repair_translation,
)
from hybridmimic_rl.motion.retarget import BVH_TO_M, retarget_bvh
from hybridmimic_rl.motion.retarget_contacts import human_flights
from hybridmimic_rl.motion.retarget_keypoints import human_keypoints, raw_keypoints, repair_glitches
from robots.t1.constants import GRAVITY

CMU = Path(__file__).resolve().parents[1] / "data" / "mocap" / "cmu"


def test_spike_and_step_are_found_and_removed_exactly():
    """x moves 1 cm per frame; frames 10-12 are 5 cm off (a spike) and everything from frame 25 is
    3 cm off (a step). The jumps are the steps 9->10, 12->13 and 24->25; the repair gives back the
    clean line (the step's offset removed from what follows)."""
    clean = np.stack([0.01 * np.arange(40), np.zeros(40), np.zeros(40)], axis=1)
    x = clean.copy()
    x[10:13, 0] += 0.05
    x[25:, 1] += 0.03
    jumps = find_jumps(np.diff(x, axis=0), 0.02, "root position")
    assert [(g.frame, round(g.size, 6)) for g in jumps] == [(9, 0.05), (12, 0.05), (24, 0.03)]
    np.testing.assert_allclose(repair_translation(x, [g.frame for g in jumps]), clean, atol=1e-12)
    assert find_jumps(np.diff(clean, axis=0), 0.02, "root position") == []


def test_rotation_spike_is_found_and_removed():
    """A yaw ramp of 0.02 rad per frame; frames 15-16 tilted 20 deg about x. The two jumps are
    found; the repair is exact before the spike and within 0.4 deg after it (the one step kept
    inside the spike, 15->16, is a world-frame step of the tilted frames: 0.02 rad about a tilted
    axis, 0.007 rad off the clean one)."""
    clean = Rotation.from_rotvec(np.c_[np.zeros(30), np.zeros(30), 0.02 * np.arange(30)]).as_matrix()
    R = clean.copy()
    R[15:17] = Rotation.from_rotvec([np.deg2rad(20.0), 0, 0]).as_matrix() @ R[15:17]  # 2 frames tilted 20 deg
    (g1, g2) = [g for g in pose_glitches(120.0, np.zeros((30, 3)), R, {}) if g.what == "root rotation"]
    assert (g1.frame, g2.frame) == (14, 16) and np.rad2deg(g1.size) == pytest.approx(20.0, abs=0.1)
    fixed = repair_rotation(R, [14, 16])
    err = np.rad2deg(Rotation.from_matrix(np.einsum("tij,tkj->tik", fixed, clean)).magnitude())
    assert err[:15].max() < 1e-9 and err.max() < 0.4 and np.rad2deg(Rotation.from_matrix(
        np.einsum("tij,tkj->tik", R, clean)).magnitude()).max() == pytest.approx(20.0)


def test_real_glitch_of_cmu_139_06_is_found_repaired_and_reported():
    """139_06 (squat), BVH frames 678-680 (excerpt frames 39-41): the skeleton solver shifts the
    whole body by 2-4 cm and tilts the pelvis 11 deg within one frame (docs/MOTIONS.md)."""
    path = CMU / "139_06_excerpt.bvh"
    raw = raw_keypoints(parse_bvh(path))
    fixed, found = repair_glitches(raw, 120.0)
    assert {(g.what, g.frame) for g in found} == {
        ("root position", 38), ("root position", 39), ("root rotation", 39), ("right foot position", 39)}
    assert max(g.size for g in found if g.what == "root position") == pytest.approx(0.042, abs=0.001)
    assert not pose_glitches(120.0, fixed["hips"], np.tile(np.eye(3), (82 - 1, 1, 1)), {})  # hips now smooth
    clip, _ = retarget_bvh(path)
    texts = [g["text"] for g in clip.meta["glitches"]]
    assert "root rotation jumps 11.4 deg between frames 40 and 41 (limit 6.6 deg)" in texts  # BVH frames
    assert all(g.passed for g in Q.clip_gates(clip))  # the robot clip has no glitch left


def glitched_backsteps(k0: int = 6, n: int = 9, up: float = 0.08):
    """76_11's standing start with a made-up glitch: from frame line ``k0`` the root jumps ``up``
    metres and follows a -g parabola for ``n`` frames (60 fps), then jumps back: a "flight" whose
    CoM falls at exactly -g, that a flight detector without glitch detection would accept."""
    m = parse_bvh(CMU / "76_11_excerpt.bvh")
    tau = np.arange(n) / m.fps
    arc = up + GRAVITY * (n - 1) / m.fps / 2 * tau - GRAVITY * tau**2 / 2
    frames = m.frames.copy()
    frames[1 + k0 : 1 + k0 + n, 1] += arc / BVH_TO_M  # Yposition (up), frame line 0 is the T-pose
    return replace(m, frames=frames, path="glitched.bvh")


def test_glitch_that_looks_like_a_flight_is_not_a_flight():
    motion = glitched_backsteps()
    raw = raw_keypoints(motion)
    end = (motion.frames.shape[0] - 2) / motion.fps
    human, _ = human_keypoints(motion.path, raw, motion.fps, motion.fps, 0.0, end)
    ok, _ = human_flights(human, motion.fps)  # no glitch information: it passes for a flight
    assert len(ok) == 1 and abs(ok[0]["com_acc"] + GRAVITY) < 0.1 * GRAVITY
    _, found = repair_glitches(raw, motion.fps)
    assert [(g.what, g.frame) for g in found] == [("root position", 5), ("root position", 14)]
    assert found[0].size == pytest.approx(0.08, abs=0.005) and found[0].limit == ROOT_POSITION.at(motion.fps)
    mask = np.zeros(human["hips"].shape[0], dtype=bool)
    mask[5:7] = mask[14:16] = True
    ok, bad = human_flights(human, motion.fps, mask)
    assert ok == [] and [b["why"] for b in bad] == ["tracking glitch"]
    clip, _ = retarget_bvh(motion)
    assert clip.meta["flights"] == [] and clip.meta["time_factor"] == 1.0  # not time-scaled
    assert [g["frame"] for g in clip.meta["glitches"]] == [6, 15]  # BVH frame numbers
    assert clip.meta["contact_schedule"]["flights"] == []
    assert all(g.passed for g in Q.clip_gates(clip))
