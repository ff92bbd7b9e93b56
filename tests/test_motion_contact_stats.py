"""Contact-schedule statistics on hand-made label sequences, and on the library's clips."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hybridmimic_rl.motion.contact_stats import FLICKER_S, clip_contact_stats, runs, schedule_stats, stats_row
from hybridmimic_rl.motion.library import load_motion


def test_runs():
    assert runs(np.array([1, 1, 0, 1, 0, 0], dtype=bool)) == [(0, 2, True), (2, 3, False), (3, 4, True),
                                                              (4, 6, False)]
    assert runs(np.zeros(0, dtype=bool)) == []
    assert runs(np.ones(3, dtype=bool)) == [(0, 3, True)]


def _hand_made():
    """Left: contact 10, swing 5, contact 2 (a 40 ms flicker), swing 8, contact 10 frames (35 at
    50 Hz); right: always in contact."""
    left = np.r_[np.ones(10), np.zeros(5), np.ones(2), np.zeros(8), np.ones(10)]
    return np.stack([left, np.ones(35)], axis=1)


def test_schedule_stats_hand_made():
    c = _hand_made()
    st = schedule_stats(c, 50.0)
    assert st.switches == (4, 0)
    assert st.min_contact_s == pytest.approx(0.04)  # the inner 2-frame contact
    assert st.min_swing_s == pytest.approx(0.10)  # the 5-frame swing
    assert st.flicker == 1  # only the 40 ms contact is shorter than 60 ms
    assert st.slide_m == 0.0 and st.penetration_m == 0.0  # no kinematics given


def test_boundary_intervals_are_not_measured():
    c = np.stack([np.r_[np.ones(1), np.zeros(30)], np.r_[np.zeros(29), np.ones(2)]], axis=1)
    st = schedule_stats(c, 50.0)  # a 1-frame contact at the start, a 2-frame one at the end
    assert st.switches == (1, 1) and st.flicker == 0
    assert math.isnan(st.min_contact_s) and math.isnan(st.min_swing_s)


def test_flicker_threshold_is_60_ms():
    for frames, flick in ((2, 1), (3, 0)):  # 40 ms and 60 ms swings at 50 Hz
        left = np.r_[np.ones(10), np.zeros(frames), np.ones(10)]
        st = schedule_stats(np.stack([left, left], axis=1), 50.0)
        assert st.flicker == 2 * flick, (frames, FLICKER_S)


def test_slide_and_penetration_hand_made():
    c = _hand_made()
    T = c.shape[0]
    xy = np.zeros((T, 2, 2))
    xy[:10, 0, 0] = np.linspace(0.0, 0.009, 10)  # left slides 9 mm during its first contact
    xy[10:15, 0, 0] = np.linspace(0.05, 0.3, 5)  # ... and moves far in the swing (not counted)
    xy[15:17, 0, 0] = 0.3
    xy[17:, 0, 0] = 0.5
    xy[:, 1, 1] = 0.1 + 0.003 * np.sin(np.arange(T))  # right wobbles by < 6 mm
    low = np.zeros((T, 2))
    low[20, 1] = -0.002
    st = schedule_stats(c, 50.0, xy, low)
    ref_right = float(np.abs(xy[:, 1, 1] - xy[0, 1, 1]).max())
    assert st.slide_m == pytest.approx(max(0.009, ref_right))
    assert st.penetration_m == pytest.approx(0.002)


def test_synthetic_walk_has_a_clean_schedule():
    st = clip_contact_stats(load_motion("walk"))
    assert st.flicker == 0 and st.penetration_m < 1e-3
    assert st.switches[0] >= 8 and st.switches[1] >= 8  # 9 steps
    assert st.min_swing_s > 0.2
    assert stats_row("walk", st).startswith("| walk | ")
