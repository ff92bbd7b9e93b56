"""The paper's five tracking metrics on hand-made trajectories."""

import math

import numpy as np
import pytest

from hybridmimic_rl.eval.metrics import BaseTrajectory, summarize, tracking_metrics
from hybridmimic_rl.math.quat_np import quat_error_magnitude


def _traj(T: int = 5) -> BaseTrajectory:
    t = np.linspace(0.0, 1.0, T)
    pos = np.stack([t, np.zeros(T), np.full(T, 0.65)], axis=1)
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (T, 1))
    return BaseTrajectory(pos=pos, quat=quat, lin_vel=np.zeros((T, 3)), ang_vel=np.zeros((T, 3)))


def test_identical_trajectories_give_zero_error() -> None:
    m = tracking_metrics(_traj(), _traj())
    assert all(v == 0.0 for v in m.as_dict().values())


def test_hand_computed_errors() -> None:
    ref = _traj(4)
    pos = ref.pos.copy()
    pos[:, 1] += np.array([0.0, 0.1, 0.2, 0.3])  # lateral drift growing linearly
    yaw = np.array([0.0, 0.2, 0.2, 0.2])  # rotation about z
    quat = np.stack([np.cos(yaw / 2), 0 * yaw, 0 * yaw, np.sin(yaw / 2)], axis=1)
    lin = np.zeros((4, 3))
    lin[:, 0] = [0.0, 0.0, 3.0, 4.0]
    ang = np.zeros((4, 3))
    ang[1, 2] = 2.0
    ev = BaseTrajectory(pos=pos, quat=quat, lin_vel=lin, ang_vel=ang)
    m = tracking_metrics(ref, ev)
    assert m.base_final_pos_error == pytest.approx(0.3)
    assert m.base_mean_pos_error == pytest.approx(0.15)
    assert m.base_mean_ori_error == pytest.approx(0.15)
    assert m.base_lin_vel_rms_error == pytest.approx(math.sqrt((9 + 16) / 4))
    assert m.base_ang_vel_rms_error == pytest.approx(math.sqrt(4 / 4))


def test_quaternion_sign_does_not_matter() -> None:
    q = np.array([[0.9, 0.1, 0.3, -0.2]])
    assert quat_error_magnitude(q, -q)[0] == pytest.approx(0.0, abs=1e-6)


def test_bad_input_is_named() -> None:
    tr = _traj(3)
    with pytest.raises(ValueError, match="BaseTrajectory.quat"):
        BaseTrajectory(pos=tr.pos, quat=tr.quat[:, :3], lin_vel=tr.lin_vel, ang_vel=tr.ang_vel)
    bad = tr.pos.copy()
    bad[2, 0] = np.nan
    with pytest.raises(ValueError, match="frame 2"):
        BaseTrajectory(pos=bad, quat=tr.quat, lin_vel=tr.lin_vel, ang_vel=tr.ang_vel)
    with pytest.raises(ValueError, match="differ in length"):
        tracking_metrics(_traj(3), _traj(4))


def test_summarize_mean_and_std() -> None:
    a = tracking_metrics(_traj(), _traj())
    ev = _traj()
    b = tracking_metrics(_traj(), BaseTrajectory(ev.pos + [0.0, 0.2, 0.0], ev.quat, ev.lin_vel, ev.ang_vel))
    s = summarize([a, b])
    assert s["base_mean_pos_error"] == pytest.approx((0.1, 0.1))
