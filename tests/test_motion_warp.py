"""Local slow-down of a retarget (hybridmimic_rl/motion/retarget_warp.py) and the non-uniform
robot clock (retarget_timing.Clock), checked against hand-made cases with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from hybridmimic_rl.motion.quality import kinematics
from hybridmimic_rl.motion.retarget_contacts import flight_frames
from hybridmimic_rl.motion.retarget_timing import Clock
from hybridmimic_rl.motion.retarget_warp import slowdown_factor, slowdown_need, warped_clock
from robots.t1.constants import DEFAULT_QPOS, GRAVITY, JOINT_NAMES, VELOCITY_LIMIT

FPS = 50.0


def standing(T: int) -> np.ndarray:
    """``(T, nq)`` the home pose on every frame."""
    return np.tile(np.asarray(DEFAULT_QPOS, dtype=np.float64), (T, 1))


def test_need_of_a_com_falling_faster_than_g() -> None:
    """The root (so the whole robot, joints fixed) falls at 2 g on every frame: slowed by ``f`` it
    falls at ``2 g / f^2``, which is ``0.7 g`` (``FORCE_MIN`` 0.3) for ``f = sqrt(2 / 0.7)``."""
    T = 21
    q = standing(T)
    t = np.arange(T) / FPS
    q[:, 2] += -0.5 * 2.0 * GRAVITY * t**2
    z = kinematics(q).com[:, 2]
    assert np.allclose(np.diff(z, 2) * FPS**2, -2.0 * GRAVITY, atol=1e-6)  # the case is what it says
    need = slowdown_need(q, FPS)
    assert np.allclose(need[1:-1], np.sqrt(2.0 / 0.7), rtol=1e-6)
    assert need[0] == pytest.approx(1.0) and need[-1] == pytest.approx(1.0)  # no central difference


def test_need_of_a_fast_hinge_and_of_a_still_pose() -> None:
    """A knee turning at 1.9x its limit needs 1.9 / 0.95 = 2.0 (slowed by 2 it turns at 0.95x);
    the still home pose needs nothing, and neither does a CoM rising at constant speed (zero
    acceleration) with a knee at half its limit."""
    j = JOINT_NAMES.index("Left_Knee_Pitch")
    q = standing(3)
    q[:, 7 + j] = 0.2 + 1.9 * VELOCITY_LIMIT[j] * np.arange(3) / FPS
    assert np.allclose(slowdown_need(q, FPS), 2.0)
    assert np.allclose(slowdown_need(standing(11), FPS), 1.0)
    q = standing(11)
    q[:, 2] += 0.3 * np.arange(11) / FPS
    q[:, 7 + j] = 0.2 + 0.5 * VELOCITY_LIMIT[j] * np.arange(11) / FPS
    assert np.allclose(slowdown_need(q, FPS), 1.0)


def test_factor_is_an_envelope_of_the_needs() -> None:
    """At least the need on every frame, exactly the need at an isolated peak, 1 from ``width`` on,
    and between two peaks never below the larger bump at that time."""
    need = np.ones(101)
    need[30], need[70] = 2.0, 1.5
    f = slowdown_factor(need, FPS, width=0.2)  # 10 frames half-width
    assert np.all(f >= need - 1e-12)
    assert f[30] == pytest.approx(2.0) and f[70] == pytest.approx(1.5)
    assert np.all(f[:21] == 1.0) and np.all(f[40:61] == 1.0) and np.all(f[80:] == 1.0)
    assert f[35] == pytest.approx(1.0 + 0.5 * (1 + np.cos(np.pi * 5 / 10)))  # half way down: 1.5
    assert np.all(np.abs(np.diff(f)) < 0.2)  # no step: the rate changes over frames


def test_clock_maps_both_ways_and_flights_follow_it() -> None:
    """A clock of rate 1 for 1 s then rate 2 for 1 s: 1.5 s human is 2 s robot and back; a flight
    at 1.2-1.3 s of the human clock is at 1.4-1.6 s of the robot's."""
    c = Clock(np.array([0.0, 1.0, 2.0]), np.array([0.0, 1.0, 3.0]))
    assert c.robot_time(np.array([0.5, 1.5])) == pytest.approx([0.5, 2.0])
    assert c.human_time(np.array([0.5, 2.0])) == pytest.approx([0.5, 1.5])
    fl = flight_frames([{"s": [1.2, 1.3]}], 150, FPS, 1.0, clock=c)
    assert np.flatnonzero(fl).tolist() == list(range(70, 80))  # 1.4 s .. 1.58 s at 50 fps
    s = c.summary()
    assert s["rate_min"] == pytest.approx(1.0) and s["rate_max"] == pytest.approx(2.0)
    assert s["human_s"] == [0.0, 1.0, 2.0]


def test_warped_clock_multiplies_the_rates() -> None:
    """A uniform Froude clock (factor 0.8) slowed by 1.5 everywhere is a uniform clock of factor
    1.2; slowed by 2 on its second half only, its robot time there runs at 1.6."""
    D = 2.0
    c = Clock(np.array([0.0, D]), np.array([0.0, 0.8 * D]))
    T = int(round(0.8 * D * FPS)) + 1
    w = warped_clock(c, np.full(T, 1.5), FPS)
    h = np.linspace(0.0, D, 9)
    assert w.robot_time(h) == pytest.approx(1.2 * h)
    f = np.where(np.arange(T) / FPS >= 0.8, 2.0, 1.0)
    w = warped_clock(c, f, FPS)
    rate = np.diff(w.robot) / np.diff(w.human)
    assert rate[: int(0.8 * FPS) - 1] == pytest.approx(0.8)
    assert rate[int(0.8 * FPS) + 1 :] == pytest.approx(1.6)


def test_slowing_divides_accelerations_by_the_factor_squared() -> None:
    """The identity the method rests on: a path sampled on a clock slowed uniformly by ``f`` has
    second differences ``1 / f^2`` of the original's (``z = sin t`` on the human clock)."""
    f = 1.7
    c = Clock(np.array([0.0, 4.0]), np.array([0.0, 4.0 * f]))
    t_robot = np.arange(int(4.0 * f * FPS)) / FPS
    z = np.sin(c.human_time(t_robot))
    acc = np.diff(z, 2) * FPS**2
    assert acc == pytest.approx(-np.sin(c.human_time(t_robot[1:-1])) / f**2, abs=1e-4)
