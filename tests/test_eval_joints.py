"""eval/joints.py's JointLog against numbers worked out by hand."""

from __future__ import annotations

import math

import pytest
import torch

from hybridmimic_rl.eval.joints import LEG_PITCH, JointLog
from robots.t1 import constants as C

n = C.NUM_JOINTS


def test_half_amplitude_and_offset_by_hand():
    """The reference swings every hinge as sin(t); the robot as 0.5 sin(t) + 0.1. Over whole periods
    std(q_ref) = 1/sqrt(2), std(q) = 0.5/sqrt(2): ratio 0.5; the RMS error is
    sqrt(mean((-0.5 sin + 0.1)^2)) = sqrt(0.125 + 0.01); the mean offset is 0.1. Steps of an env
    that is not live are not counted."""
    log = JointLog(n, "cpu")
    T = 400
    for k in range(T):
        s = math.sin(2 * math.pi * k / T)
        q_ref = torch.full((2, n), s)
        q = torch.full((2, n), 0.5 * s + 0.1)
        q[1] = 50.0  # env 1 is not live: its values must not count
        log.record(q, q_ref, torch.tensor([True, False]))
    out = log.summary()
    assert log.samples == T
    assert out["leg_amplitude_ratio"] == pytest.approx(0.5, abs=1e-6)  # float32 inputs
    assert out["joint_rms_err_rad"] == pytest.approx(math.sqrt(0.125 + 0.01), abs=1e-6)  # float32 inputs
    row = out["per_joint"]["Left_Knee_Pitch"]
    assert row["amplitude_ratio"] == pytest.approx(0.5, abs=1e-6)  # float32 inputs
    assert row["mean_offset_rad"] == pytest.approx(0.1, abs=1e-6)  # float32 inputs
    assert set(LEG_PITCH) <= set(out["per_joint"]) and len(LEG_PITCH) == 6


def test_still_reference_has_no_ratio_and_empty_log_has_none():
    log = JointLog(n, "cpu")
    for k in range(10):
        q_ref = torch.zeros(1, n)
        q_ref[0, C.JOINT_NAMES.index("Left_Knee_Pitch")] = 0.3 * (k % 2)  # only one leg hinge moves
        log.record(torch.zeros(1, n), q_ref, torch.tensor([True]))
    out = log.summary()
    assert out["per_joint"]["Right_Knee_Pitch"]["amplitude_ratio"] is None  # its reference is still
    assert out["leg_amplitude_ratio"] == 0.0  # the one moving hinge is held still
    empty = JointLog(n, "cpu").summary()
    assert empty == {"joint_rms_err_rad": None, "leg_amplitude_ratio": None, "per_joint": {}}
