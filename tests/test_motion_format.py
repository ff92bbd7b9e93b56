"""Clip format: FK vs MuJoCo, velocities vs analytic, contact labels, npz round trip, bad files, show."""

from __future__ import annotations

import json
import time
import warnings

import mujoco
import numpy as np
import pytest

from hybridmimic_rl.math.quat_np import quat_error_magnitude as quat_angle
from hybridmimic_rl.math.quat_np import quat_exp
from hybridmimic_rl.motion import (
    JointLimitWarning,
    MotionFormatError,
    check_joint_limits,
    clip_from_trajectory,
    load_clip,
    reorder_joints,
    save_clip,
)
from hybridmimic_rl.motion.clip import contact_labels
from hybridmimic_rl.motion.fk import forward_kinematics, load_model
from hybridmimic_rl.motion.library import (
    BUILTIN_DURATIONS,
    BUILTIN_MOTIONS,
    MOTION_DIR,
    load_motion,
    motion_path,
)
from robots.t1.constants import (
    BODY_NAMES,
    DEFAULT_BASE_HEIGHT,
    DEFAULT_JOINT_POS,
    FOOT_GEOMS,
    JOINT_NAMES,
    T1_XML,
)

FPS = 50.0
AXIS = np.array([0.3, -0.2, 1.0]) / np.linalg.norm([0.3, -0.2, 1.0])
OMEGA = 0.8  # rad/s root rotation rate about AXIS


def analytic(t: np.ndarray):
    """Root translating + rotating at a constant rate about a fixed axis; sinusoidal joints."""
    pos = np.stack([0.3 * t, 0.05 * np.sin(2 * t), DEFAULT_BASE_HEIGHT + 0.02 * np.cos(3 * t)], axis=1)
    quat = quat_exp(OMEGA * t[:, None] * AXIS)
    amp, w, ph = 0.15, 2.0 + 0.1 * np.arange(len(JOINT_NAMES)), 0.3 * np.arange(len(JOINT_NAMES))
    jp = DEFAULT_JOINT_POS + amp * np.sin(w * t[:, None] + ph)
    jv = amp * w * np.cos(w * t[:, None] + ph)
    lin = np.stack([0.3 + 0 * t, 0.1 * np.cos(2 * t), -0.06 * np.sin(3 * t)], axis=1)
    return pos, quat, jp, jv, lin


@pytest.fixture(scope="module")
def clip():
    t = np.arange(150) / FPS
    pos, quat, jp, _, _ = analytic(t)
    return clip_from_trajectory(pos, quat, jp, FPS, meta={"source": "test"})


def test_fk_matches_mujoco_on_random_frames():
    model = mujoco.MjModel.from_xml_path(str(T1_XML))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    T = 20
    lo, hi = model.jnt_range[1:, 0], model.jnt_range[1:, 1]
    jp = rng.uniform(lo, hi, size=(T, len(JOINT_NAMES)))
    rp = rng.normal(size=(T, 3))
    rq = rng.normal(size=(T, 4))
    rq /= np.linalg.norm(rq, axis=1, keepdims=True)
    t0 = time.perf_counter()
    fk = forward_kinematics(rp, rq, jp)
    assert time.perf_counter() - t0 < 1.0
    gid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in FOOT_GEOMS]
    signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], dtype=float)
    for t in range(T):
        data.qpos[:] = np.concatenate([rp[t], rq[t], jp[t]])
        mujoco.mj_forward(model, data)
        np.testing.assert_allclose(fk.body_pos_w[t], data.xpos[1:], atol=1e-12)
        assert np.max(quat_angle(fk.body_quat_w[t], data.xquat[1:])) < 1e-7
        for k, g in enumerate(gid):  # lowest of the 8 box corners, enumerated explicitly
            corners = data.geom_xpos[g] + (signs * model.geom_size[g]) @ data.geom_xmat[g].reshape(3, 3).T
            assert fk.foot_min_z[t, k] == pytest.approx(corners[:, 2].min(), abs=1e-12)


def test_velocities_match_mujoco_analytic(clip):
    """FD body velocities vs MuJoCo's mj_objectVelocity at the analytic qvel (interior frames)."""
    model = load_model()
    data = mujoco.MjData(model)
    t = np.arange(clip.num_frames) / FPS
    pos, quat, jp, jv, lin = analytic(t)
    res = np.zeros(6)
    worst_lin = worst_ang = 0.0
    for k in range(5, clip.num_frames - 5, 7):
        data.qpos[:] = np.concatenate([pos[k], quat[k], jp[k]])
        mujoco.mj_kinematics(model, data)
        R = data.xmat[1].reshape(3, 3)
        data.qvel[:] = np.concatenate([lin[k], R.T @ (OMEGA * AXIS), jv[k]])  # free ang vel is local
        mujoco.mj_forward(model, data)
        for b in range(len(BODY_NAMES)):
            mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_XBODY, b + 1, res, 0)
            worst_ang = max(worst_ang, np.abs(clip.body_ang_vel_w[k, b] - res[:3]).max())
            worst_lin = max(worst_lin, np.abs(clip.body_lin_vel_w[k, b] - res[3:]).max())
        np.testing.assert_allclose(clip.joint_vel[k], jv[k], atol=5e-3)
    # central differences, h = 0.02 s: O(h^2) errors of a few 1e-3 for these rates
    assert worst_lin < 2e-2 and worst_ang < 2e-2, (worst_lin, worst_ang)
    np.testing.assert_allclose(
        clip.body_ang_vel_w[:, 0], np.tile(OMEGA * AXIS, (clip.num_frames, 1)), atol=1e-9
    )


def test_contact_labels_hand_made_profile():
    z = np.array([[0.02, 0.0], [0.0069, 0.0], [0.0071, -0.001], [0.0, 0.0], [0.003, 0.1]])
    v = np.zeros((5, 2, 3))
    v[3, 0] = [0.5, 0.0, 0.0]  # low but sliding fast
    v[1, 1] = [0.0, 0.29, 0.0]  # low and slow (just under 0.3 m/s)
    expected = np.array([[0, 1], [1, 1], [0, 1], [0, 1], [1, 0]], dtype=float)
    np.testing.assert_array_equal(contact_labels(z, v, 0.007, 0.3), expected)


def test_contact_labels_from_foot_height():
    """Flat feet lifted by a known height profile h(t): contact iff h < 7 mm and feet slow."""
    stand = forward_kinematics(
        np.array([[0, 0, DEFAULT_BASE_HEIGHT]]), np.array([[1.0, 0, 0, 0]]), DEFAULT_JOINT_POS[None]
    )
    z0 = DEFAULT_BASE_HEIGHT - stand.foot_min_z[0, 0]  # root height with the soles on z = 0
    up = 0.0015 * np.arange(1, 15)  # 1.5 mm / frame = 0.075 m/s: slow, no value equals 7 mm
    h = np.concatenate([np.zeros(20), up, np.full(10, up[-1]), up[::-1] - 0.0015, np.zeros(20)])
    T = len(h)
    x = np.where(np.arange(T) >= T - 10, 0.02 * (np.arange(T) - (T - 11)), 0.0)  # last 10 slide at 1 m/s
    root = np.stack([x, np.zeros(T), z0 + h], axis=1)
    c = clip_from_trajectory(root, np.tile([1.0, 0, 0, 0], (T, 1)), np.tile(DEFAULT_JOINT_POS, (T, 1)), FPS)
    expected = ((h < 0.007) & (np.arange(T) < T - 11)).astype(float)  # frame T-11 moves (central diff)
    assert expected.sum() > 30 and (1 - expected).sum() > 30
    np.testing.assert_array_equal(c.contact[:, 0], expected)
    np.testing.assert_array_equal(c.contact[:, 1], expected)
    assert c.meta["contact_height"] == 0.007


def test_round_trip_equal(clip, tmp_path):
    path = save_clip(clip, tmp_path / "c.npz")
    back = load_clip(path)
    for k in (
        "joint_pos",
        "joint_vel",
        "body_pos_w",
        "body_quat_w",
        "body_lin_vel_w",
        "body_ang_vel_w",
        "contact",
    ):
        np.testing.assert_array_equal(getattr(back, k), getattr(clip, k))
    assert back.fps == clip.fps and back.meta == clip.meta
    assert back.joint_names == JOINT_NAMES and back.body_names == BODY_NAMES
    assert [p.name for p in tmp_path.iterdir()] == ["c.npz"]  # no temp files left
    with np.load(path, allow_pickle=False) as z:  # plain arrays, meta as a JSON string
        assert json.loads(str(z["meta"]))["source"] == "test"


def _write_raw(clip, path, **override):
    d = {
        "fps": np.array(clip.fps),
        "joint_names": np.array(JOINT_NAMES),
        "body_names": np.array(BODY_NAMES),
        "meta": np.array(json.dumps(clip.meta)),
    }
    for k in (
        "joint_pos",
        "joint_vel",
        "body_pos_w",
        "body_quat_w",
        "body_lin_vel_w",
        "body_ang_vel_w",
        "contact",
    ):
        d[k] = getattr(clip, k)
    d.update(override)
    np.savez(path, **{k: v for k, v in d.items() if v is not None})
    return path


def test_joint_reordering_by_name(clip, tmp_path):
    perm = np.random.default_rng(1).permutation(len(JOINT_NAMES))
    path = _write_raw(
        clip,
        tmp_path / "p.npz",
        joint_names=np.array(JOINT_NAMES)[perm],
        joint_pos=clip.joint_pos[:, perm],
        joint_vel=clip.joint_vel[:, perm],
    )
    back = load_clip(path)
    np.testing.assert_array_equal(back.joint_pos, clip.joint_pos)
    np.testing.assert_array_equal(back.joint_vel, clip.joint_vel)
    names = list(np.array(JOINT_NAMES)[perm])
    np.testing.assert_array_equal(reorder_joints(clip.joint_pos[:, perm], names), clip.joint_pos)


@pytest.mark.parametrize("cut", [0.5, 0.95])
def test_truncated_npz(clip, tmp_path, cut):
    path = save_clip(clip, tmp_path / "t.npz")
    raw = path.read_bytes()
    path.write_bytes(raw[: int(len(raw) * cut)])
    with pytest.raises(MotionFormatError, match="t.npz.*not a readable npz"):
        load_clip(path)


def test_corrupt_and_missing_file(tmp_path):
    bad = tmp_path / "junk.npz"
    bad.write_bytes(b"PK\x03\x04" + bytes(range(256)) * 4)
    with pytest.raises(MotionFormatError, match="junk.npz"):
        load_clip(bad)
    with pytest.raises(FileNotFoundError, match="nope.npz"):
        load_clip(tmp_path / "nope.npz")


def test_missing_field(clip, tmp_path):
    path = _write_raw(clip, tmp_path / "m.npz", contact=None)
    with pytest.raises(MotionFormatError, match=r"m.npz: missing field\(s\) \['contact'\]"):
        load_clip(path)


def test_unknown_joint_names(clip, tmp_path):
    names = list(JOINT_NAMES)
    names[3] = "Left_Wing"
    path = _write_raw(clip, tmp_path / "u.npz", joint_names=np.array(names))
    with pytest.raises(
        MotionFormatError, match=r"u.npz.*unknown \['Left_Wing'\], missing \['Left_Shoulder_Roll'\]"
    ):
        load_clip(path)


def test_nan_row(clip, tmp_path):
    jp = clip.joint_pos.copy()
    jp[37, 4] = np.nan
    path = _write_raw(clip, tmp_path / "n.npz", joint_pos=jp)
    with pytest.raises(MotionFormatError, match="n.npz: field 'joint_pos' has a non-finite value.*frame 37"):
        load_clip(path)


@pytest.mark.parametrize("fps", [0.0, -50.0, np.nan])
def test_bad_fps(clip, tmp_path, fps):
    path = _write_raw(clip, tmp_path / "f.npz", fps=np.array(fps))
    with pytest.raises(MotionFormatError, match="f.npz: field 'fps'"):
        load_clip(path)
    with pytest.raises(MotionFormatError, match="'fps'"):
        clip_from_trajectory(clip.root_pos_w, clip.root_quat_w, clip.joint_pos, fps)


def test_bad_quaternion_norm(clip, tmp_path):
    q = clip.body_quat_w.copy()
    q[12, 5] *= 1.1
    path = _write_raw(clip, tmp_path / "q.npz", body_quat_w=q)
    with pytest.raises(MotionFormatError, match=f"body_quat_w' frame 12 body {BODY_NAMES[5]}"):
        load_clip(path)


def test_save_invalid_writes_nothing(clip, tmp_path):
    from dataclasses import replace

    jv = clip.joint_vel.copy()
    jv[3, 0] = np.inf
    with pytest.raises(MotionFormatError, match="joint_vel"):
        save_clip(replace(clip, joint_vel=jv), tmp_path / "bad.npz")
    with pytest.raises(MotionFormatError, match="meta"):
        save_clip(replace(clip, meta={"x": object()}), tmp_path / "bad.npz")
    assert list(tmp_path.iterdir()) == []


def test_joint_limits_reported(clip, tmp_path):
    knee = JOINT_NAMES.index("Left_Knee_Pitch")
    jp = clip.joint_pos.copy()
    jp[10, knee] = -0.25  # range [0, 2.34]
    path = _write_raw(clip, tmp_path / "l.npz", joint_pos=jp)
    with pytest.warns(JointLimitWarning, match="Left_Knee_Pitch by 0.2500 rad at frame 10"):
        back = load_clip(path)
    assert check_joint_limits(back) == {"Left_Knee_Pitch": (pytest.approx(0.25), 10)}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_clip(_write_raw(clip, tmp_path / "ok.npz"))


def test_library_names_and_errors(tmp_path):
    paper = ("walk", "sidestep", "backstep", "kick", "walk_to_kneel", "run_circle", "jump")
    assert BUILTIN_MOTIONS == (*paper, "arm_wave")  # + the CPU profile's standing clip
    assert BUILTIN_DURATIONS["walk"] == 7.0 and BUILTIN_DURATIONS["sidestep"] == 6.5
    assert set(BUILTIN_DURATIONS) == set(BUILTIN_MOTIONS)
    assert motion_path("kick") == MOTION_DIR / "kick.npz" and MOTION_DIR.name == "motions"
    with pytest.raises(FileNotFoundError, match="walk, sidestep.*jump.*python scripts/make_motions.py"):
        load_motion("moonwalk")
    with pytest.raises(KeyError, match="built-in motions"):
        motion_path("moonwalk")


def test_load_motion_by_path(clip, tmp_path):
    path = save_clip(clip, tmp_path / "c.npz")
    np.testing.assert_array_equal(load_motion(path).joint_pos, clip.joint_pos)
    slow = load_motion(path, fps_out=25.0)
    assert slow.fps == 25.0 and slow.num_frames == 75
    np.testing.assert_allclose(slow.joint_pos, clip.joint_pos[::2][:75], atol=1e-12)


def test_show_writes_rrd(clip, tmp_path):
    import rerun as rr

    from hybridmimic_rl.motion.show import main

    src = save_clip(clip, tmp_path / "c.npz")
    out = tmp_path / "viz" / "c.rrd"
    assert main([str(src), "--out", str(out)]) == 0
    assert out.stat().st_size > 0
    store = rr.chunk.RrdReader(out).store()
    paths = set(store.schema().entity_paths())
    expected = {f"/world/robot/{b}" for b in BODY_NAMES} | {
        "/world/skeleton",
        "/world/base_trajectory",
        "/plots/contact/left",
        "/plots/contact/right",
        "/world/robot/left_foot_link/geoms/left_foot",
    }
    assert expected <= paths, expected - paths
    assert f"/plots/contact/left rows={clip.num_frames}" in store.summary()
