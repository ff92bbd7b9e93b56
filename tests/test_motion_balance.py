"""The retargeter's stance balance step (:mod:`hybridmimic_rl.motion.retarget_balance`) on a
hand-made stance sequence: the T1 stands in its home pose, shifts onto its left foot and lifts the
right one 4 cm for 1 s, and puts it down again, while the pelvis target stays at the midline (as
a kinematic retarget of a narrower human would leave it). Without the balance step the CoM stays
between the feet, ~10 cm off the stance foot, and the ZMP gate fails; with it the CoM moves over
the stance foot, the gate passes and the stance soles stay where they were pinned."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from hybridmimic_rl.motion import quality as Q
from hybridmimic_rl.motion.retarget_balance import (
    balance_stance,
    pass_score,
    single_support_phase,
    zmp_reference,
)
from hybridmimic_rl.motion.retarget_solve import IK_FRAMES, ground_align, solve
from hybridmimic_rl.motion.retarget_targets import HEEL_DOWN, heel_allowance, min_jerk
from robots.t1.constants import DEFAULT_QPOS, T1_XML

FPS = 50.0
LIFT = 0.04  # m, right sole in the air


def home_targets(T: int) -> dict[str, np.ndarray]:
    """IK targets of the home pose held for ``T`` frames (the retargeter's keys)."""
    m = mujoco.MjModel.from_xml_path(str(T1_XML))
    d = mujoco.MjData(m)
    d.qpos[:] = DEFAULT_QPOS
    mujoco.mj_kinematics(m, d)

    def pos(key):
        spec = IK_FRAMES[key]
        return (d.site(spec.name) if spec.frame_type == "site" else d.body(spec.name)).xpos.copy()

    R = d.body("Waist").xmat.reshape(3, 3).copy()
    tg = {"pelvis": np.tile(pos("pelvis"), (T, 1)), "pelvis_R": np.tile(R, (T, 1, 1)),
          "trunk_R": np.tile(d.body("Trunk").xmat.reshape(3, 3), (T, 1, 1))}
    sides = {"l": ("lf", "lk", "le", "lh"), "r": ("rf", "rk", "re", "rh")}
    for s, (sole, knee, elbow, hand) in sides.items():
        for key, frame in (("sole", sole), ("knee", knee), ("elbow", elbow), ("hand", hand)):
            tg[f"{s}_{key}"] = np.tile(pos(frame), (T, 1))
        tg[f"{s}_yaw"], tg[f"{s}_pitch"], tg[f"{s}_pin"] = np.zeros(T), np.zeros(T), np.ones(T)
    return tg


@pytest.fixture(scope="module")
def one_leg():
    """Targets, schedule and first-pass IK: double support 0.5 s, left single support 1 s (right
    sole up ``LIFT``), double support 0.5 s."""
    T, a, b = 100, 25, 75
    tg = home_targets(T)
    stance = np.ones((T, 2), dtype=bool)
    stance[a:b, 1] = False
    k = np.arange(T)
    up = LIFT * (min_jerk(np.clip((k - a) / 8, 0, 1)) - min_jerk(np.clip((k - b + 8) / 8, 0, 1)))
    tg["r_sole"] = tg["r_sole"] + np.c_[np.zeros((T, 2)), up]
    tg["r_knee"] = tg["r_knee"] + np.c_[np.zeros((T, 2)), up]
    tg["r_pin"] = stance[:, 1].astype(float)
    q0 = solve(tg)
    return tg, stance, (a, b), q0


def zmp_gate(q, stance):
    q = ground_align(q, stance)
    return Q.gate_zmp(Q.kinematics(q), stance.astype(np.float32), FPS), Q.kinematics(q)


def test_balance_moves_the_com_over_the_stance_foot(one_leg):
    tg, stance, (a, b), q0 = one_leg
    flight = np.zeros(stance.shape[0], dtype=bool)
    before, kin0 = zmp_gate(q0, stance)
    left_y = tg["l_sole"][0, 1]
    mid = slice(a + 10, b - 10)
    # before: the CoM stays near the midline, ~10 cm from the left sole's axis; the gate fails
    assert np.abs(kin0.com[mid, 1] - left_y).min() > 0.08
    assert not before.passed and before.value < -0.02
    q, shifted, target = balance_stance(q0, tg, stance, flight, FPS, solve, method="reference")
    after, kin = zmp_gate(q, stance)
    assert after.passed, after
    # the CoM is over the stance foot (the reference point is ZMP_INWARD = 2 cm inside its axis)
    assert np.abs(kin.com[mid, 1] - left_y).max() < 0.03
    np.testing.assert_allclose(kin.com[:, :2], target[:, :2], atol=3e-3)
    np.testing.assert_allclose(kin.com[:, 2], kin0.com[:, 2], atol=5e-3)  # the height is kept
    # the stance soles stay where they were pinned; the pelvis moved sideways by ~the CoM change
    np.testing.assert_allclose(kin.sole[:, 0], kin0.sole[:, 0], atol=1e-3)
    np.testing.assert_allclose(kin.sole[stance[:, 1], 1], kin0.sole[stance[:, 1], 1], atol=1e-3)
    shift = q[:, 1] - q0[:, 1]
    assert 0.07 < shift[mid].mean() < 0.13
    np.testing.assert_array_equal(shifted["l_sole"], tg["l_sole"])  # a pinned sole's target stays
    for g in (Q.gate_skate(kin, stance, FPS), Q.gate_hover(kin, stance)):
        assert g.passed, g


def test_least_shift_balance_moves_the_com_less_and_passes_the_gate(one_leg):
    """The default method (retarget_zmp.constrained_com): the same one-leg stance passes the ZMP
    gate with its 5 mm margin, the pinned soles stay, and the pelvis moves less than the reference
    method moves it (which pulls the ZMP to a point 2 cm inside the foot's axis)."""
    tg, stance, (a, b), q0 = one_leg
    flight = np.zeros(stance.shape[0], dtype=bool)
    q_ref, _, _ = balance_stance(q0, tg, stance, flight, FPS, solve, method="reference")
    q, shifted, target = balance_stance(q0, tg, stance, flight, FPS, solve)
    after, kin = zmp_gate(q, stance)
    _, kin0 = zmp_gate(q0, stance)
    assert after.passed and after.value >= 0.005, after
    np.testing.assert_allclose(kin.sole[:, 0], kin0.sole[:, 0], atol=1e-3)
    np.testing.assert_array_equal(shifted["l_sole"], tg["l_sole"])
    mid = slice(a + 10, b - 10)
    shift, shift_ref = np.abs(q[mid, 1] - q0[mid, 1]), np.abs(q_ref[mid, 1] - q0[mid, 1])
    assert 0.02 < shift.mean() < shift_ref.mean()
    for g in (Q.gate_skate(kin, stance, FPS), Q.gate_hover(kin, stance)):
        assert g.passed, g


def test_zmp_reference_and_heel_allowance():
    stance = np.array([[1, 1]] * 3 + [[1, 0]] * 5 + [[1, 1]] * 3 + [[0, 0]] * 2 + [[0, 1]] * 3, dtype=bool)
    tg = home_targets(stance.shape[0])
    p = zmp_reference(tg, stance, FPS)
    assert np.isnan(p[11:13]).all() and np.isfinite(p[:11]).all() and np.isfinite(p[13:]).all()
    ly, ry = tg["l_sole"][0, 1], tg["r_sole"][0, 1]
    np.testing.assert_allclose(p[3:8, 1], ly - 0.02)  # single support: 2 cm inside the left axis
    np.testing.assert_allclose(p[13:, 1], ry + 0.02)
    assert np.all(np.diff(p[3:8, 0]) > 0)  # rolling heel to toe
    np.testing.assert_allclose(single_support_phase(stance)[3:8, 0], np.linspace(-1, 1, 5))
    # the heel of a stance foot stays down while the other foot is up, and fades in after it lands
    h = heel_allowance(stance[:, 1])
    assert (h[3:8] == 0).all() and (h[11:13] == 0).all() and 0 < h[0] < h[2] <= 1


def test_heel_of_the_foot_that_stays_comes_down_before_the_other_lifts():
    """Double support, then the right foot rolls off (frame 20) while the left stays: with
    ``own`` the left heel may lift early in the double support but is down (0) on the right foot's
    last stance frame, falling over ``HEEL_DOWN`` frames; the right foot, which leaves first, keeps
    its full allowance. A two-footed take-off (both stances end together inside the clip) brings
    both heels down (a flat-footed push-off); two stances that run to the clip's end limit neither."""
    T = 40
    left = np.ones(T, dtype=bool)
    right = np.zeros(T, dtype=bool)
    right[:20] = True
    h_left = heel_allowance(right, own=left)
    assert h_left[19] == 0.0 and (h_left[20:] == 0).all()  # on the last double-support frame and after
    assert h_left[19 - HEEL_DOWN] == pytest.approx(1.0) and np.all(np.diff(h_left[19 - HEEL_DOWN:20]) < 0)
    np.testing.assert_array_equal(heel_allowance(left, own=right), heel_allowance(left))  # leaves first
    np.testing.assert_array_equal(heel_allowance(right), np.r_[min_jerk(np.arange(1, 21) / 5), np.zeros(20)])
    both = np.zeros(T, dtype=bool)
    both[:20] = True  # a two-footed take-off at frame 20
    np.testing.assert_array_equal(heel_allowance(both, own=both), h_left)
    both[:] = True  # standing to the clip's last frame
    np.testing.assert_array_equal(heel_allowance(both, own=both), heel_allowance(both))


def test_balance_returns_its_best_pass_not_its_last(one_leg):
    """The least-shift passes are judged by the gates (``pass_score``) and the best is returned: an
    IK whose last pass falls back to the unbalanced first pass (which fails ``zmp``) still gives the
    balanced clip of the pass before."""
    tg, stance, _, q0 = one_leg
    flight = np.zeros(stance.shape[0], dtype=bool)
    calls = []

    def last_pass_bad(targets, **kw):
        calls.append(1)
        return q0 if len(calls) == 3 else solve(targets, **kw)

    q, _, _ = balance_stance(q0, tg, stance, flight, FPS, last_pass_bad, iters=3)
    assert len(calls) == 3
    assert pass_score(q0, stance, flight, FPS)[1] > 0.0  # the unbalanced pass fails zmp (margin < 0)
    assert zmp_gate(q, stance)[0].passed and not np.array_equal(q, q0)
    assert pass_score(q, stance, flight, FPS) < pass_score(q0, stance, flight, FPS)


def test_pushing_height_lowers_a_dip_to_at_most_the_allowed_fall_and_nothing_else():
    """A 7 cm pelvis drop over 3 frames and back (walk_cmu's reach dip) falls at 58 m/s^2 on its
    first frame; the pushing height is below it, falls no faster than (1 - FORCE_MIN) g and equals
    it away from the dip; flight frames are left as they are."""
    from hybridmimic_rl.motion.retarget_force import FORCE_MIN, pushing_height
    from robots.t1.constants import GRAVITY

    fps = 50.0
    t = np.arange(100) / fps
    z = 0.7 - 0.07 * np.clip((t - 1.0) / 0.06, 0, 1) + 0.07 * np.clip((t - 1.12) / 0.06, 0, 1)
    acc = lambda x: (x[2:] - 2 * x[1:-1] + x[:-2]) * fps**2  # noqa: E731
    assert acc(z).min() < -50.0
    zn = pushing_height(z, fps)
    assert np.all(zn <= z + 1e-12) and acc(zn).min() >= -(1.0 - FORCE_MIN) * GRAVITY - 1e-6
    changed = np.flatnonzero(z - zn > 1e-9)
    assert changed.min() >= 40 and changed.max() <= 65 and (z - zn).max() < 0.03  # local
    free = np.zeros(100, dtype=bool)
    free[45:60] = True
    assert np.array_equal(pushing_height(z, fps, free=free)[45:60], z[45:60])


def test_flight_path_is_ballistic_between_the_stance_frames_either_side():
    from hybridmimic_rl.motion.retarget_flight import flight_path
    from robots.t1.constants import GRAVITY

    fps, T = 50.0, 40
    com = np.zeros((T, 3))
    com[:, 2] = 0.5 + 0.01 * np.arange(T)
    com[15, 2] -= 0.009  # the IK misses the push-off frame
    flight = np.zeros(T, dtype=bool)
    flight[16:26] = True
    out = flight_path(com, flight, fps)
    assert np.array_equal(out[~flight], com[~flight])  # stance frames are the IK's
    d2 = (out[2:, 2] - 2 * out[1:-1, 2] + out[:-2, 2]) * fps**2
    np.testing.assert_allclose(d2[15:25], -GRAVITY, atol=1e-9)  # frames 16 .. 25, edges included
