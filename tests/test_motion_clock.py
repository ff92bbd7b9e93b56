"""The retargeter's non-uniform robot clock (hybridmimic_rl/motion/retarget_timing.Clock,
``retarget_bvh(clock=)``), checked against hand-made cases with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from hybridmimic_rl.motion.retarget_contacts import flight_frames
from hybridmimic_rl.motion.retarget_timing import Clock

FPS = 50.0


def test_clock_maps_both_ways_and_flights_follow_it() -> None:
    """A clock of rate 1 for 1 s then rate 2 for 1 s: 1.5 s human is 2 s robot and back; a flight
    at 1.2-1.3 s of the human clock is at 1.4-1.6 s of the robot's (frames 70-79 at 50 fps)."""
    c = Clock(np.array([0.0, 1.0, 2.0]), np.array([0.0, 1.0, 3.0]))
    assert c.robot_time(np.array([0.5, 1.5])) == pytest.approx([0.5, 2.0])
    assert c.human_time(np.array([0.5, 2.0])) == pytest.approx([0.5, 1.5])
    fl = flight_frames([{"s": [1.2, 1.3]}], 150, FPS, 1.0, clock=c)
    assert np.flatnonzero(fl).tolist() == list(range(70, 80))
    s = c.summary()
    assert s["rate_min"] == pytest.approx(1.0) and s["rate_max"] == pytest.approx(2.0)
    assert s["human_s"] == [0.0, 1.0, 2.0] and s["robot_s"] == [0.0, 1.0, 3.0]


def test_uniform_clock_is_the_time_factor() -> None:
    """The two-knot clock ``(0, 0), (D, D f)`` gives the frames of ``time_factor = f``: a flight at
    0.5-0.6 s of the human clock lands on the same frames either way, and slowing divides a path's
    second differences by ``f^2`` (``z = sin t`` on the human clock, sampled on the robot's)."""
    f, D = 1.7, 4.0
    c = Clock(np.array([0.0, D]), np.array([0.0, D * f]))
    T = int(D * f * FPS)
    fl = [{"s": [0.5, 0.6]}]
    assert np.array_equal(flight_frames(fl, T, FPS, f), flight_frames(fl, T, FPS, 1.0, clock=c))
    t_robot = np.arange(T) / FPS
    z = np.sin(c.human_time(t_robot))
    acc = np.diff(z, 2) * FPS**2
    assert acc == pytest.approx(-np.sin(c.human_time(t_robot[1:-1])) / f**2, abs=1e-4)
    assert c.summary()["human_s"] == [0.0, D]  # only the knots where the rate changes
