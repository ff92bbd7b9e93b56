"""The last retargeting edit, the floor only pushes (:mod:`hybridmimic_rl.motion.retarget_vertical`):
hand-computed cases of the height QP and the no-op path."""

from __future__ import annotations

import numpy as np
import pytest

from hybridmimic_rl.motion.retarget_vertical import (
    FORCE_MIN,
    least_second_difference,
    push_com_height,
    pushing_correction,
)
from robots.t1.constants import DEFAULT_QPOS, GRAVITY

FPS = 50.0
LO = -(1.0 - FORCE_MIN) * GRAVITY / FPS**2  # least second difference off a flight, m (-2.747 mm)


def test_least_second_difference_is_the_force_bound_off_a_flight_and_nan_in_it():
    flight = np.array([False, False, True, True, False, False])
    lo = least_second_difference(flight, FPS)
    assert lo.shape == (4,)  # frames 1 .. 4
    assert lo[0] == pytest.approx(-0.7 * 9.81 / 2500.0, rel=1e-3) and lo[3] == lo[0]
    assert np.isnan(lo[1]) and np.isnan(lo[2])  # frames 2 and 3 fly


def test_a_one_frame_bump_is_lowered_and_its_neighbours_raised_by_the_hand_computed_amount():
    # z = (0, 10 mm, 0): second difference -20 mm, the force (g - 0.02 * 2500) / g = -4.1 weights.
    # One active row D d = r, r = LO + 0.02; the least |d|^2 + s |D d|^2 is d = r / 6 (1, -2, 1)
    # for every s (P D^T = D^T (1 + 6 s)): 2.876 mm up either side, 5.751 mm down in the middle.
    z = np.array([0.0, 0.01, 0.0])
    r = LO + 0.02
    for smooth in (0.0, 30.0):
        d = pushing_correction(z, np.zeros(3, dtype=bool), FPS, smooth=smooth)
        np.testing.assert_allclose(d, r / 6.0 * np.array([1.0, -2.0, 1.0]), atol=1e-9)
        assert (z + d)[0] - 2 * (z + d)[1] + (z + d)[2] == pytest.approx(LO, abs=1e-9)
    assert d[1] == pytest.approx(-5.751e-3, abs=1e-6)


def test_a_path_that_already_pushes_is_left_exactly_as_it_is():
    t = np.arange(40) / FPS
    z = 0.55 + 0.02 * np.sin(2 * np.pi * t)  # |z''| <= 0.02 (2 pi)^2 = 0.79 m/s^2 < 0.7 g
    assert not np.any(pushing_correction(z, np.zeros(40, dtype=bool), FPS))


def test_flight_frames_stay_ballistic_and_the_landing_is_softened():
    # a -g parabola over frames 2..8 (flight 3..6), then the CoM drops 5 cm more on frame 9 and stays:
    # frame 8 falls faster than g (-14 g). The flight's second differences are kept at -g dt^2.
    T, dt = 12, 1.0 / FPS
    k = np.arange(T)
    z = 0.6 - 0.5 * GRAVITY * (np.clip(k, 2, 8) - 2) ** 2 * dt**2 - 0.05 * (k >= 9)
    flight = (k >= 3) & (k <= 6)
    d = pushing_correction(z, flight, FPS)
    zn = z + d
    dd = zn[:-2] - 2 * zn[1:-1] + zn[2:]  # frames 1 .. T-2
    np.testing.assert_allclose(dd[2:6], -GRAVITY * dt**2, atol=1e-12)  # frames 3-6: ballistic
    off = np.r_[0, 1, 6, 7, 8, 9]  # rows of frames 1, 2, 7, 8, 9, 10
    assert np.all(dd[off] >= LO - 1e-12)
    assert (z[:-2] - 2 * z[1:-1] + z[2:])[7] < 2 * LO  # before: the landing frame 8 broke the bound


def test_push_com_height_does_not_solve_when_the_floor_already_pushes():
    qpos = np.tile(DEFAULT_QPOS, (10, 1))  # standing still: force 1 weight on every frame

    def no_ik(*_args, **_kwargs):
        raise AssertionError("no IK pass is needed")

    stance = np.ones((10, 2), dtype=bool)
    q, d = push_com_height(qpos, {}, stance, np.zeros(10, dtype=bool), FPS, no_ik)
    assert q is qpos and not np.any(d)
