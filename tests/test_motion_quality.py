"""Quality gates: hand-made violations are caught; every built-in clip passes every gate."""

from __future__ import annotations

import numpy as np
import pytest

from hybridmimic_rl.motion import quality as Q
from hybridmimic_rl.motion.clip import load_clip
from hybridmimic_rl.motion.library import BUILTIN_DURATIONS, BUILTIN_MOTIONS, motion_path
from robots.t1.constants import DEFAULT_QPOS


def _standing(T: int = 50) -> np.ndarray:
    q = np.tile(DEFAULT_QPOS, (T, 1))
    q[:, 2] += 0.00085  # home pose has the soles 0.85 mm below the floor
    return q


def _qpos(clip) -> np.ndarray:
    return np.concatenate([clip.body_pos_w[:, 0], clip.body_quat_w[:, 0], clip.joint_pos], axis=1)


def test_standing_passes_everything():
    q = _standing()
    res = Q.run_gates(q, 50.0, np.ones((50, 2)), duration=1.0)
    assert all(g.passed for g in res), [str(g) for g in res]


def test_joint_limit_violation_is_caught():
    q = _standing()
    q[10, 7 + 14] = -0.05  # left knee below its 0 lower limit
    g = Q.gate_joint_limits(q)
    assert not g.passed and g.value == pytest.approx(0.05)


def test_joint_speed_violation_is_caught():
    q = _standing()
    q[25, 7 + 14] += 0.7  # knee jumps 0.7 rad for one frame: 17.5 rad/s > 14.7 rad/s
    g = Q.gate_joint_speed(q, 50.0)
    assert not g.passed and g.value == pytest.approx(17.5 / 14.7, rel=1e-6)


def test_floor_penetration_is_caught():
    q = _standing()
    q[20:25, 2] -= 0.01
    g = Q.gate_floor(Q.kinematics(q))
    assert not g.passed and g.value == pytest.approx(0.01, abs=1e-4)


def test_stance_slip_is_caught():
    q = _standing()
    q[:, 0] += np.linspace(0.0, 0.05, 50)  # whole robot drags 5 cm while both feet are in contact
    g = Q.gate_slip(Q.kinematics(q), np.ones((50, 2)))
    assert not g.passed and g.value == pytest.approx(0.05, abs=1e-4)


def test_zmp_outside_support_is_caught():
    T = 100
    q = _standing(T)
    t = np.arange(T) / 50.0
    q[:, 1] = 0.1 * np.sin(2 * np.pi * 2.0 * t)  # 2 Hz lateral shaking: |ZMP - CoM| ~ z w^2 A ~ 0.9 m
    g = Q.gate_zmp(Q.kinematics(q), np.ones((T, 2)), 50.0)
    assert not g.passed and g.value < -0.3


def test_zmp_of_a_static_pose_is_the_com():
    com = np.tile([0.1, 0.02, 0.55], (30, 1))
    p, force = Q.zmp_trajectory(com, 50.0)
    np.testing.assert_allclose(p, com[:, :2])
    np.testing.assert_allclose(force, 1.0)


def test_support_polygon_distance_hand_case():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1.0]])
    assert Q.signed_distance_inside(np.array([0.5, 0.5]), square) == pytest.approx(0.5)
    assert Q.signed_distance_inside(np.array([1.2, 0.5]), square) == pytest.approx(-0.2)


def test_support_without_area_is_measured():
    """One foot on its toe edge supports on a segment (and a point on a point): the ZMP can be on
    it, never inside it; the distance is minus the distance to it."""
    edge = np.array([[0.0, -0.05], [0.0, 0.05], [0.0, -0.05], [0.0, 0.05]])  # a toe edge's corners
    assert Q.signed_distance_inside(np.array([0.0, 0.0]), edge) == pytest.approx(0.0)
    assert Q.signed_distance_inside(np.array([0.03, 0.01]), edge) == pytest.approx(-0.03)
    assert Q.signed_distance_inside(np.array([0.0, 0.09]), edge) == pytest.approx(-0.04)
    assert Q.signed_distance_inside(np.array([0.3, 0.4]), np.zeros((1, 2))) == pytest.approx(-0.5)
    assert Q.signed_distance_inside(np.zeros(2), np.zeros((0, 2))) == -np.inf


def test_zmp_is_not_judged_where_the_acceleration_is_extrapolated():
    """The first and last frame have no central second difference (the smoothed acceleration
    copies its neighbour's there): they and the two frames next to them are not judged. A 5 mm
    step of the whole robot on the last frame would put that "ZMP" 0.7 m off; the same step in
    the middle of the clip fails the gate."""
    q = _standing(50)
    judged = Q.zmp_frames(Q.kinematics(q), np.ones((50, 2)), 50.0)
    assert np.flatnonzero(~judged).tolist() == [0, 1, 2, 47, 48, 49]
    end, mid = q.copy(), q.copy()
    end[-1, 0] += 0.005
    mid[25:, 0] += 0.005
    kin = Q.kinematics(end)
    p, _ = Q.zmp_trajectory(kin.com, 50.0)
    assert p[-1, 0] - kin.com[-1, 0] < -0.5  # the extrapolated end frame
    assert Q.gate_zmp(kin, np.ones((50, 2)), 50.0).passed
    g = Q.gate_zmp(Q.kinematics(mid), np.ones((50, 2)), 50.0)
    assert not g.passed and g.value < -0.03 and "below 5 mm" in g.detail


def test_alternation():
    c = np.ones((40, 2))
    c[5:10, 0] = 0
    c[15:20, 1] = 0
    c[25:30, 0] = 0
    assert Q.gate_alternate(c).passed
    c[32:36, 0] = 0
    assert not Q.gate_alternate(c).passed


@pytest.mark.parametrize("name", BUILTIN_MOTIONS)
def test_builtin_clip_passes_gates(name):
    """Every gate, with skate and hover judged on the clip's planned contact schedule (meta)."""
    clip = load_clip(motion_path(name))
    assert clip.fps == 50.0
    assert motion_path(name).stat().st_size < 800_000
    assert "Apache-2.0" in clip.meta["licence"] and "no third-party data" in clip.meta["source"]
    sched = Q.schedule_masks(clip.meta, clip.num_frames, clip.fps)
    assert sched is not None and sched[0].any(axis=0).all()  # both feet stand somewhere
    res = Q.run_gates(_qpos(clip), clip.fps, clip.contact, duration=BUILTIN_DURATIONS[name], zmp=True,
                      speed=True, schedule=sched)
    assert all(g.passed for g in res), "\n".join(str(g) for g in res)
    assert {g.name for g in res} >= {"foot_skate", "foot_hover", "contact_schedule", "glitch"}


def test_kneel_touches_the_floor_with_the_right_knee():
    clip = load_clip(motion_path("walk_to_kneel"))
    kin = Q.kinematics(_qpos(clip))
    shank = kin.geom_names.index("right_shank")
    assert kin.geom_low[-1, shank] < Q.TOUCH_Z  # knee on the floor at the end
    assert clip.contact[-1, 0] == 1.0  # left foot planted


def test_run_and_jump_have_flight_phases():
    for name in ("run_circle", "jump"):
        clip = load_clip(motion_path(name))
        flight = clip.contact.max(axis=1) == 0.0
        assert flight.sum() >= 6, name
        kin = Q.kinematics(_qpos(clip))
        foot = [kin.geom_names.index(g) for g in ("left_foot", "right_foot")]
        assert kin.geom_low[flight][:, foot].min() > 0.0  # both feet off the floor


def test_flight_acceleration_is_a_least_squares_fit():
    rng = np.random.default_rng(0)
    t = np.arange(30) / 100.0
    z = 1.0 + 2.0 * t - 4.0 * t**2 + rng.normal(0.0, 1e-4, t.size)
    a = Q.flight_acceleration(z, 100.0, 0, 30)
    k = np.arange(1, 29)
    ref = 2.0 * np.linalg.lstsq(np.stack([np.ones(28), t[k], t[k] ** 2], 1), z[k], rcond=None)[0][2]
    assert a == pytest.approx(ref, rel=1e-9) and a == pytest.approx(-8.0, rel=0.05)


def test_builtin_flights_fall_at_g_on_every_frame():
    """The synthetic jump's and run's planned flights are ballistic frame by frame (they are planned
    as -g parabolas): every interior frame within 1 % of -g."""
    for name in ("jump", "run_circle"):
        clip = load_clip(motion_path(name))
        _, flight = Q.schedule_masks(clip.meta, clip.num_frames, clip.fps)
        found = Q.flights(Q.kinematics(_qpos(clip)).com[:, 2], flight, clip.fps)
        judged = [f for f in found if f.judged]
        assert len(judged) >= 3, name
        acc = np.concatenate([f.acc for f in judged])
        np.testing.assert_allclose(acc, -9.81, rtol=0.01)
