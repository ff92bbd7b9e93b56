"""Motion synthesis: swing curves, batch ZMP preview, height profiles, whole-body IK, clip builders."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from hybridmimic_rl.motion.ik import FrameSpec, IKConfig, WholeBodyIK
from hybridmimic_rl.motion.library import BUILTIN_MOTIONS, motion_path
from hybridmimic_rl.motion.synth.build import BUILDERS, JOINT_SPACE, synthesize
from hybridmimic_rl.motion.synth.com import (
    GRAVITY,
    HeightProfile,
    PreviewWeights,
    zmp_of_com,
    zmp_preview_batch,
)
from hybridmimic_rl.motion.synth.swing import LEFT, RIGHT, FootPose, Swing, bump, foot_tracks, min_jerk
from robots.t1.constants import DEFAULT_QPOS, T1_XML


def test_builders_cover_the_library():
    assert (*BUILDERS, *JOINT_SPACE) == BUILTIN_MOTIONS


def test_arm_wave_stands_still_and_matches_the_stored_clip():
    """The CPU profile's clip: root fixed in the home pose, only the arm joints move, the quality
    gates pass (feet flat, no slip, ZMP inside the support), and the stored file is this clip."""
    from hybridmimic_rl.motion.clip import clip_from_trajectory, load_clip
    from hybridmimic_rl.motion.quality import run_gates
    from robots.t1.constants import JOINT_NAMES

    root_pos, root_quat, q, fps = JOINT_SPACE["arm_wave"]()
    np.testing.assert_array_equal(root_pos, np.tile(DEFAULT_QPOS[:3], (len(q), 1)))
    np.testing.assert_array_equal(root_quat, np.tile(DEFAULT_QPOS[3:7], (len(q), 1)))
    moving = {JOINT_NAMES[i] for i in np.flatnonzero(np.ptp(q, axis=0) > 0)}
    assert moving == {f"{s}_{j}" for s in ("Left", "Right") for j in ("Shoulder_Pitch", "Elbow_Pitch")}
    np.testing.assert_array_equal(q[0], DEFAULT_QPOS[7:])
    clip = clip_from_trajectory(root_pos, root_quat, q, fps, JOINT_NAMES)
    assert clip.contact.all()  # both feet in contact throughout
    qpos = np.concatenate([root_pos, root_quat, q], 1)
    gates = run_gates(qpos, fps, clip.contact, duration=6.0, speed=True)
    assert all(g.passed for g in gates), [str(g) for g in gates]
    stored = load_clip(motion_path("arm_wave"))
    np.testing.assert_allclose(stored.joint_pos, q, atol=1e-6)


def test_min_jerk_and_bump_have_flat_ends():
    h = 1e-4
    for f in (min_jerk, bump):
        for x in (0.0, 1.0):
            d1 = (f(np.array(x + h)) - f(np.array(x - h))) / (2 * h)
            assert abs(float(d1)) < 1e-6
    assert float(min_jerk(np.array(1.0))) == 1.0 and float(bump(np.array(0.5))) == pytest.approx(1.0)


def test_foot_tracks_swing_lifts_and_lands_at_rest():
    t = np.arange(0, 2.0, 0.002)
    init = (FootPose(0.0, 0.1), FootPose(0.0, -0.1))
    tr = foot_tracks(init, [Swing(LEFT, 0.5, 1.0, FootPose(0.3, 0.1), 0.06)], t)
    inside = (t > 0.5) & (t < 1.0)
    assert not tr.contact[inside, LEFT].any() and tr.contact[:, RIGHT].all()
    assert tr.pos[inside, LEFT, 2].max() == pytest.approx(0.06, abs=1e-5)
    v = np.gradient(tr.pos[:, LEFT], 0.002, axis=0)
    k_td = np.searchsorted(t, 1.0)
    assert np.abs(v[k_td]).max() < 1e-3  # zero velocity at touch-down
    np.testing.assert_allclose(tr.pos[-1, LEFT], [0.3, 0.1, 0.0])


def _dense_preview(p_ref, z, dt, c0, c1, w):
    """Independent float64 dense least-squares of the same preview cost."""
    T = len(z)
    zdd = np.zeros(T)
    zdd[1:-1] = (z[2:] - 2 * z[1:-1] + z[:-2]) / dt**2
    rows, rhs = [], []
    for k in range(1, T - 1):
        r = np.zeros(T)
        r[k] = 1.0
        a = z[k] / (GRAVITY + zdd[k])
        r[k - 1 : k + 2] -= a * np.array([1.0, -2.0, 1.0]) / dt**2
        rows.append(np.sqrt(w.Qe) * r)
        rhs.append(np.sqrt(w.Qe) * p_ref[k])
    for k in range(T - 3):
        r = np.zeros(T)
        r[k : k + 4] = np.sqrt(w.R) * np.array([-1.0, 3.0, -3.0, 1.0]) / dt**3
        rows.append(r)
        rhs.append(0.0)
    for k, v in [(0, c0), (1, c0), (2, c0), (T - 3, c1), (T - 2, c1), (T - 1, c1)]:
        r = np.zeros(T)
        r[k] = np.sqrt(w.rest)
        rows.append(r)
        rhs.append(np.sqrt(w.rest) * v)
    return np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)[0]


def test_zmp_preview_matches_dense_solve_and_tracks_a_step():
    dt, T = 0.02, 200
    t = np.arange(T) * dt
    p_ref = np.zeros((T, 2))
    p_ref[:, 1] = np.where((t > 1.0) & (t < 2.5), 0.1, 0.0)
    z = 0.55 + 0.02 * np.sin(t)  # varying height exercises the g + z_ddot term
    w = PreviewWeights()
    c = zmp_preview_batch(p_ref, z, dt, np.zeros(2), np.zeros(2), w)
    ref = _dense_preview(p_ref[:, 1], z, dt, 0.0, 0.0, w)
    np.testing.assert_allclose(c[:, 1], ref, atol=1e-7)
    np.testing.assert_allclose(c[:, 0], 0.0, atol=1e-9)
    p = zmp_of_com(c, z, dt)
    mid = (t > 1.5) & (t < 2.2)
    assert np.abs(p[mid, 1] - 0.1).max() < 0.01  # ZMP settles on the reference
    assert c[:, 1].max() < 0.1  # CoM stays inside the ZMP excursion (no overshoot)


def test_zmp_preview_flight_is_ballistic():
    dt, T = 0.02, 150
    t = np.arange(T) * dt
    p_ref = np.column_stack([np.clip((t - 0.5) * 0.4, 0.0, 0.4), np.zeros(T)])
    flight = (t > 1.2) & (t < 1.5)
    p_ref[flight] = np.nan
    c = zmp_preview_batch(p_ref, np.full(T, 0.55), dt, np.zeros(2), np.array([0.4, 0.0]))
    acc = (c[2:] - 2 * c[1:-1] + c[:-2]) / dt**2
    assert np.abs(acc[flight[1:-1]]).max() < 0.05 * np.abs(acc).max() + 1e-3


def test_height_profile_joins_flight_and_stance():
    hp = HeightProfile(0.58, [])
    hp.hold_until(0.5)
    hp.go(1.0, 0.58, 1.0, -0.5 * GRAVITY)
    hp.fly(1.2)
    hp.go(1.6, 0.5, a0=-0.5 * GRAVITY)
    hp.hold_until(2.0)
    t = np.arange(0, 2.0, 0.001)
    z = hp(t)
    v = np.gradient(z, 0.001)
    assert np.abs(np.diff(z)).max() < 2e-3  # continuous
    k = np.searchsorted(t, 1.0)
    assert v[k] == pytest.approx(1.0, abs=1e-2)
    fl = (t > 1.01) & (t < 1.19)
    acc = np.gradient(v, 0.001)
    np.testing.assert_allclose(acc[fl], -GRAVITY, atol=1e-3)


def test_ik_reaches_targets_of_a_known_pose():
    """Targets taken from MuJoCo FK of a hand-made pose are reached from the home pose."""
    model = mujoco.MjModel.from_xml_path(str(T1_XML))
    data = mujoco.MjData(model)
    q_true = DEFAULT_QPOS.copy()
    q_true[7 + 11 : 7 + 17] = [-0.5, 0.1, 0.05, 0.9, -0.4, -0.05]  # left leg
    q_true[2] -= 0.03
    data.qpos[:] = q_true
    mujoco.mj_kinematics(model, data)
    targets = {}
    for key, site in (("lf", "left_sole"), ("rf", "right_sole")):
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, data.site(site).xmat)
        targets[key] = (data.site(site).xpos.copy(), quat)
    targets["trunk"] = (data.xpos[1].copy(), data.xquat[1].copy())
    cfg = IKConfig(frames={
        "lf": FrameSpec("left_sole", "site", 100.0, 30.0),
        "rf": FrameSpec("right_sole", "site", 100.0, 30.0),
        "trunk": FrameSpec("Trunk", "body", 100.0, 30.0),
    }, iters=100, posture_cost=1e-6)
    ik = WholeBodyIK(cfg)
    ik.solve_frame(targets)
    for key in targets:
        assert np.linalg.norm(ik.frame_error(key)) < 1e-4


def test_ik_respects_joint_limits_for_unreachable_targets():
    cfg = IKConfig(frames={"lf": FrameSpec("left_sole", "site", 100.0, 0.0)}, iters=50)
    ik = WholeBodyIK(cfg)
    q = ik.solve_frame({"lf": (np.array([0.05, 0.106, 2.0]), None)})  # far above the head
    rng = ik.model.jnt_range[1:]
    assert np.all(q[7:] >= rng[:, 0] - 1e-9) and np.all(q[7:] <= rng[:, 1] + 1e-9)


@pytest.fixture(scope="module")
def walk_traj():
    return synthesize("walk")


def test_synthesis_is_reproducible_and_matches_the_stored_clip(walk_traj):
    from hybridmimic_rl.motion.clip import load_clip

    again = synthesize("walk")
    np.testing.assert_array_equal(walk_traj.qpos, again.qpos)
    stored = load_clip(motion_path("walk"))
    np.testing.assert_allclose(stored.joint_pos, walk_traj.joint_pos, atol=1e-6)
    np.testing.assert_allclose(stored.body_pos_w[:, 0], walk_traj.root_pos, atol=1e-6)


def test_walk_starts_and_ends_standing(walk_traj):
    for k in (0, -1):
        assert np.abs(walk_traj.joint_pos[k] - DEFAULT_QPOS[7:]).max() < 0.05
        assert walk_traj.root_pos[k, 2] == pytest.approx(DEFAULT_QPOS[2], abs=0.005)
    assert walk_traj.root_pos[-1, 0] > 0.9  # walked forward ~0.96 m
    assert walk_traj.max_foot_err < 1e-4 and walk_traj.max_com_err < 1e-4
