"""Parameters of the HybridMimic centroidal controller (paper Sec. III-A, Table IV) and small helpers.

Conventions shared by every implementation (torch, Warp kernel, numpy):

* ``F = [F_1; F_2]`` with ``F_i = [F_i,lin; F_i,ang]`` (world frame, torque about foot point i),
  ``i = 0`` left foot, ``i = 1`` right foot.
* ``xdot = [CoM linear velocity; base angular velocity]`` and ``xdot_cmd`` in the world frame.
* ``g_hat = [0, 0, -gravity, 0, 0, 0]`` so that a standing robot with ``xddot_cmd = 0`` gets
  ``sum F_z = m * gravity`` from ``A F = xddot_cmd - g_hat`` (eq. 8).
* Contact state ``w`` is clamped to ``[w_min, w_max]`` before ``exp(-w)`` (default ``[-10, 10]``):
  ``e^{10} = 2.2e4`` is already a factor ``4.8e8`` between the two ends, more only makes the
  cost matrix singular in float32.
* PD sign: the paper writes ``u_PD = K_P (q_cmd - q) + K_D qdot`` (eq. 6) with a negative ``K_D``
  implied; we use positive damping gains and ``u_PD = K_P (q_cmd - q) - K_D qdot``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from robots.t1.constants import GRAVITY, NUM_JOINTS, TORQUE_LIMIT

N_FEET = 2
N_F = 6 * N_FEET  # size of the stacked wrench F (12)


@dataclasses.dataclass(frozen=True)
class CentroidalParams:
    """Gains of the centroidal controller (Table IV) and its numerical safeguards.

    Scalars multiply identity blocks: ``K_vel = diag(K_vel_lin I3, K_vel_ang I3)`` (eq. 10),
    ``W = K_tau diag(tau_limit^-2)`` (reference-torque cost of eq. 11),
    ``D_i = diag(e^{-w_i} K_lin I3, e^{-w_i} K_ang I3)`` (contact cost of eq. 11).

    ``use_rtc=False`` is the paper's "-RTC" ablation (reference-torque cost removed: the
    effective ``K_tau`` is 0 and ``Q = 2 D``). ``eps_reg`` is the smallest pivot allowed in the
    Cholesky factorisations of the Jacobi-equilibrated (unit-diagonal) ``Q`` and ``A Q^-1 A^T``;
    it only acts when a system is numerically singular (degenerate J with ``w`` large).
    """

    K_vel_lin: float = 5.0
    K_vel_ang: float = 10.0
    K_tau: float = 100.0
    K_lin: float = 1e-3
    K_ang: float = 0.02
    tau_limit: tuple[float, ...] = tuple(float(t) for t in TORQUE_LIMIT)
    use_rtc: bool = True
    eps_reg: float = 1e-7
    w_min: float = -10.0
    w_max: float = 10.0
    gravity: float = GRAVITY

    def __post_init__(self) -> None:
        tau = tuple(float(t) for t in np.asarray(self.tau_limit, dtype=np.float64).reshape(-1))
        object.__setattr__(self, "tau_limit", tau)
        if len(tau) != NUM_JOINTS:
            raise ValueError(f"CentroidalParams.tau_limit: expected {NUM_JOINTS} values, got {len(tau)}")
        if not all(math.isfinite(t) and t > 0 for t in tau):
            raise ValueError(f"CentroidalParams.tau_limit must be finite and > 0, got {tau}")
        for name in ("K_lin", "K_ang", "eps_reg"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"CentroidalParams.{name} must be finite and > 0 (Q must stay SPD), got {v}")
        for name in ("K_vel_lin", "K_vel_ang", "K_tau", "gravity"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"CentroidalParams.{name} must be finite and >= 0, got {v}")
        if not (math.isfinite(self.w_min) and math.isfinite(self.w_max) and self.w_min < self.w_max):
            raise ValueError(f"CentroidalParams: need finite w_min < w_max, got {self.w_min}, {self.w_max}")

    @classmethod
    def from_cfg(cls, cfg, *, use_rtc: bool | None = None) -> CentroidalParams:
        """The gains of a config object or mapping with ``K_vel_lin, K_vel_ang, K_tau, K_lin, K_ang``
        (the env's ``ControllerCfg``, the deploy metadata's ``"controller"`` dict) and, where it has
        them, ``tau_limit`` and ``use_rtc``; ``use_rtc`` given here wins (the variant decides)."""
        get = cfg.get if isinstance(cfg, dict) else lambda k, d=None: getattr(cfg, k, d)
        kw = {k: float(get(k)) for k in ("K_vel_lin", "K_vel_ang", "K_tau", "K_lin", "K_ang")}
        if get("tau_limit") is not None:
            kw["tau_limit"] = tuple(get("tau_limit"))
        rtc = use_rtc if use_rtc is not None else get("use_rtc", True)
        return cls(**kw, use_rtc=bool(rtc))

    @property
    def K_tau_eff(self) -> float:
        """K_tau actually used: 0 for the -RTC ablation."""
        return self.K_tau if self.use_rtc else 0.0

    def torque_weight(self) -> np.ndarray:
        """Diagonal of W = K_tau diag(tau_limit^-2) (n,), float64 (eq. 11)."""
        return self.K_tau_eff / np.asarray(self.tau_limit, dtype=np.float64) ** 2

    def K_vel(self) -> np.ndarray:
        """Diagonal of K_vel (6,), float64 (eq. 10)."""
        return np.array([self.K_vel_lin] * 3 + [self.K_vel_ang] * 3, dtype=np.float64)

    def contact_weight(self) -> np.ndarray:
        """Per-foot nominal contact weights [K_lin I3, K_ang I3] (6,), float64 (eq. 11)."""
        return np.array([self.K_lin] * 3 + [self.K_ang] * 3, dtype=np.float64)

    def g_hat(self) -> np.ndarray:
        """g_hat = [g; 0] with g = (0, 0, -gravity) (eq. 4)."""
        return np.array([0.0, 0.0, -self.gravity, 0.0, 0.0, 0.0], dtype=np.float64)


@dataclasses.dataclass(frozen=True)
class FCSContactMap:
    """FCS ablation: the contact state comes from the reference's contact labels, not the policy.

    Paper: ``w = 1`` for a contact frame, ``w = 0`` for swing. Note that ``e^{-w}`` separates the
    two only by a factor e; larger values (e.g. ``w_contact = 5, w_swing = -5``) are allowed.
    """

    w_contact: float = 1.0
    w_swing: float = 0.0


def contact_state_from_labels(labels, fcs: FCSContactMap = FCSContactMap()):
    """Map reference contact labels {0, 1} (..., 2) to contact states w (FCS ablation).

    Works for torch tensors and numpy arrays; a label > 0.5 counts as contact.
    """
    if hasattr(labels, "new_full"):  # torch
        import torch

        return torch.where(labels > 0.5, labels.new_full((), fcs.w_contact), labels.new_full((), fcs.w_swing))
    arr = np.asarray(labels)
    return np.where(arr > 0.5, fcs.w_contact, fcs.w_swing).astype(
        arr.dtype if arr.dtype.kind == "f" else float
    )


def pd_torque(q_cmd, q, qd, K_P, K_D):
    """u_PD = K_P (q_cmd - q) - K_D qd (eq. 6 with positive damping gains; torch or numpy)."""
    return K_P * (q_cmd - q) - K_D * qd
