"""Sim-to-sim / sim-to-real tracking metrics of the paper (Sec. IV, metrics (a)-(e)).

The paper compares the rollout in the training environment (``train``, a good approximation of
the reference after training) with the rollout under evaluation (``eval``: MuJoCo C or the real
robot).  Both are base (trunk) trajectories sampled at the same instants.

All functions take numpy arrays with a leading time axis ``T`` and return floats.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from hybridmimic_rl.math.quat_np import quat_error_magnitude


@dataclass(frozen=True)
class BaseTrajectory:
    """Base (trunk) trajectory: world position (T,3), quaternion wxyz (T,4), world linear and
    angular velocity (T,3) each."""

    pos: np.ndarray
    quat: np.ndarray
    lin_vel: np.ndarray
    ang_vel: np.ndarray

    def __post_init__(self) -> None:
        T = self.pos.shape[0]
        for name, width in (("pos", 3), ("quat", 4), ("lin_vel", 3), ("ang_vel", 3)):
            arr = np.asarray(getattr(self, name))
            if arr.ndim != 2 or arr.shape != (T, width):
                raise ValueError(f"BaseTrajectory.{name}: expected shape ({T}, {width}), got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                bad = int(np.argwhere(~np.isfinite(arr))[0, 0])
                raise ValueError(f"BaseTrajectory.{name}: non-finite value at frame {bad}")
        if T == 0:
            raise ValueError("BaseTrajectory: empty trajectory")


@dataclass(frozen=True)
class TrackingMetrics:
    """The paper's five metrics (Table V columns)."""

    base_final_pos_error: float  # (a) m
    base_mean_pos_error: float  # (b) m
    base_mean_ori_error: float  # (c) rad
    base_lin_vel_rms_error: float  # (d) m/s
    base_ang_vel_rms_error: float  # (e) rad/s

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def tracking_metrics(train: BaseTrajectory, eval_: BaseTrajectory) -> TrackingMetrics:
    """Metrics (a)-(e) between the training-environment rollout and the evaluation rollout.

    (a) L2 norm of the base position error at the end of the clip; (b) its mean over the clip;
    (c) mean rotation angle between the base orientations; (d) RMS over time of the L2 norm of
    the base linear-velocity error; (e) the same for the angular velocity.
    """
    if train.pos.shape != eval_.pos.shape:
        n_train, n_eval = train.pos.shape[0], eval_.pos.shape[0]
        raise ValueError(f"trajectories differ in length: train {n_train}, eval {n_eval}")
    pos_err = np.linalg.norm(eval_.pos - train.pos, axis=-1)
    ori_err = quat_error_magnitude(eval_.quat, train.quat)
    vel_err = np.linalg.norm(eval_.lin_vel - train.lin_vel, axis=-1)
    ang_err = np.linalg.norm(eval_.ang_vel - train.ang_vel, axis=-1)
    return TrackingMetrics(
        base_final_pos_error=float(pos_err[-1]),
        base_mean_pos_error=float(pos_err.mean()),
        base_mean_ori_error=float(ori_err.mean()),
        base_lin_vel_rms_error=float(np.sqrt(np.mean(vel_err**2))),
        base_ang_vel_rms_error=float(np.sqrt(np.mean(ang_err**2))),
    )


def summarize(runs: list[TrackingMetrics]) -> dict[str, tuple[float, float]]:
    """Mean and standard deviation of each metric over repeated runs (the paper's "x ± y")."""
    if not runs:
        raise ValueError("summarize: no runs")
    keys = runs[0].as_dict().keys()
    values = {k: np.array([r.as_dict()[k] for r in runs]) for k in keys}
    return {k: (float(v.mean()), float(v.std())) for k, v in values.items()}
