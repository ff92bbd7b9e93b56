"""How much of the reference's joint motion a tracking rollout reproduces.

BeyondMimic's tracking terms (and :mod:`.track`'s errors) compare body positions relative to the
anchor, averaged over every tracked body, arms and head included; a policy that keeps its legs
nearly still while the reference crouches, steps and jumps still scores a few centimetres there.
This module measures the joints directly over the live steps of a set of rollouts:

* ``joint_rms_err_rad``: ``sqrt(mean (q - q_ref)^2)`` over all hinges and live steps;
* per hinge, ``amplitude_ratio = std(q) / std(q_ref)`` over the set's live steps (1: the
  reference's range of motion; 0: the joint held still), and ``leg_amplitude_ratio``, its mean
  over the leg pitch hinges (:data:`LEG_PITCH`), which carry a crouch, a step and a jump.

The standard deviations pool every episode's live steps, so they are meaningful for a set whose
episodes cover the same phases (``eval.track``'s from-phase-0 set).
"""

from __future__ import annotations

import torch

from robots.t1 import constants as C

LEG_PITCH = tuple(f"{side}_{j}_Pitch" for side in ("Left", "Right") for j in ("Hip", "Knee", "Ankle"))
MIN_REF_STD_RAD = 1e-3  # a hinge whose reference moves less has no amplitude ratio


class JointLog:
    """Float64 sums over live steps of ``q``, ``q^2``, ``q_ref``, ``q_ref^2`` and ``(q - q_ref)^2``."""

    def __init__(self, num_joints: int, device) -> None:
        self.sums = torch.zeros(5, num_joints, dtype=torch.float64, device=device)
        self.samples = 0

    def record(self, q: torch.Tensor, q_ref: torch.Tensor, live: torch.Tensor) -> None:
        """Add the joints ``q (N, n)`` and reference joints ``q_ref (N, n)`` of the envs ``live (N,)``."""
        m = live[:, None].double()
        q, r = q.double(), q_ref.double()
        self.sums += (torch.stack([q, q * q, r, r * r, (q - r) ** 2]) * m).sum(1)
        self.samples += int(live.sum())

    def summary(self, names: tuple[str, ...] = C.JOINT_NAMES) -> dict:
        """``joint_rms_err_rad``, ``leg_amplitude_ratio`` and ``per_joint`` rows (None when no step
        was live)."""
        if self.samples == 0:
            return {"joint_rms_err_rad": None, "leg_amplitude_ratio": None, "per_joint": {}}
        s_q, s_qq, s_r, s_rr, s_e = (self.sums / self.samples).cpu().unbind(0)
        std_q = (s_qq - s_q**2).clamp_min(0.0).sqrt()
        std_r = (s_rr - s_r**2).clamp_min(0.0).sqrt()
        rows = {}
        for i, name in enumerate(names):
            ratio = float(std_q[i] / std_r[i]) if float(std_r[i]) >= MIN_REF_STD_RAD else None
            rows[name] = {"amplitude_ratio": ratio, "rms_err_rad": float(s_e[i].sqrt()),
                          "mean_offset_rad": float(s_q[i] - s_r[i])}  # fmt: skip
        legs = [rows[j]["amplitude_ratio"] for j in LEG_PITCH if rows[j]["amplitude_ratio"] is not None]
        return {
            "joint_rms_err_rad": float(s_e.mean().sqrt()),
            "leg_amplitude_ratio": sum(legs) / len(legs) if legs else None,
            "per_joint": rows,
        }
