"""Observation terms (paper Table I), noise (Table III) and the 4-step history.

Actor group ``"policy"`` (one frame = the baseline observation, ``4 n + 6 = 98`` values)::

    [q_ref - q0 (n) | qd_ref (n) | v_B (3) | omega_B (3) | q - q0 (n) | qd (n)]

Joint positions are relative to the default pose ``q0`` (an offset, as Isaac Lab's
``joint_pos_rel``); ``v_B``/``omega_B`` are the trunk's velocities in the trunk frame. The group is
the last ``history`` frames stacked oldest first: ``(N, history * 98)``; after a reset the
history is filled with the reset frame. Noise (Table III, uniform) is added to ``v_B``,
``omega_B``, ``q``, ``qd`` of the actor frame only.

Critic group ``"critic"`` (privileged, current step, 18 values)::

    [p_ref (3) | p (3) | R_ref[:, :2] (6) | R[:, :2] (6)]

positions relative to the env origin (each world is its own scene, origin 0). The critic also
sees ``"policy"`` through ``obs_groups = {"critic": ["policy", "critic"]}``.
"""

from __future__ import annotations

import torch

from robots.t1 import constants as C

from .config import ObservationsCfg
from .math_utils import quat_apply_inverse, rot6d

n = C.NUM_JOINTS
POLICY_TERMS: tuple[tuple[str, int], ...] = (
    ("q_ref", n),
    ("qd_ref", n),
    ("base_lin_vel_b", 3),
    ("base_ang_vel_b", 3),
    ("q", n),
    ("qd", n),
)
CRITIC_TERMS: tuple[tuple[str, int], ...] = (("p_ref", 3), ("p", 3), ("R_ref", 6), ("R", 6))
POLICY_FRAME_DIM = sum(d for _, d in POLICY_TERMS)
CRITIC_DIM = sum(d for _, d in CRITIC_TERMS)


def term_slices(terms: tuple[tuple[str, int], ...]) -> dict[str, slice]:
    out, i = {}, 0
    for name, d in terms:
        out[name] = slice(i, i + d)
        i += d
    return out


def base_velocities_b(qpos: torch.Tensor, qvel: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Trunk linear / angular velocity in the trunk frame from MuJoCo's free joint
    (``qvel[:, :3]`` world-frame linear, ``qvel[:, 3:6]`` body-frame angular)."""
    return quat_apply_inverse(qpos[:, 3:7], qvel[:, :3]), qvel[:, 3:6]


def policy_frame(
    ref_joint_pos: torch.Tensor,
    ref_joint_vel: torch.Tensor,
    qpos: torch.Tensor,
    qvel: torch.Tensor,
    default_joint_pos: torch.Tensor,
) -> torch.Tensor:
    """One noise-free actor frame (Table I, baseline observation)."""
    v_b, w_b = base_velocities_b(qpos, qvel)
    return torch.cat(
        [
            ref_joint_pos - default_joint_pos,
            ref_joint_vel,
            v_b,
            w_b,
            qpos[:, 7:] - default_joint_pos,
            qvel[:, 6:],
        ],
        dim=-1,
    )


def noise_scale(cfg: ObservationsCfg, device: torch.device) -> torch.Tensor:
    """Per-entry uniform noise half-width of an actor frame (Table III), zeros for reference terms."""
    parts = [
        torch.zeros(2 * n),
        torch.full((3,), cfg.noise_base_lin_vel),
        torch.full((3,), cfg.noise_base_ang_vel),
        torch.full((n,), cfg.noise_joint_pos),
        torch.full((n,), cfg.noise_joint_vel),
    ]
    return torch.cat(parts).to(device)


def add_uniform_noise(x: torch.Tensor, half_width: torch.Tensor, gen: torch.Generator | None) -> torch.Tensor:
    u = torch.rand(x.shape, device=x.device, generator=gen) * 2.0 - 1.0
    return x + u * half_width


def critic_obs(
    ref_pos: torch.Tensor, ref_quat: torch.Tensor, pos: torch.Tensor, quat: torch.Tensor, origin: torch.Tensor
) -> torch.Tensor:
    """Privileged critic terms (Table I): base positions (relative to the env origin), 6-D rotations."""
    return torch.cat([ref_pos - origin, pos - origin, rot6d(ref_quat), rot6d(quat)], dim=-1)


class History:
    """Stacked last ``length`` frames, oldest first, in one persistent ``(N, length, d)`` buffer."""

    def __init__(self, num_envs: int, length: int, dim: int, device: torch.device) -> None:
        self.buf = torch.zeros(num_envs, length, dim, device=device)

    def push(self, frame: torch.Tensor) -> None:
        self.buf[:, :-1] = self.buf[:, 1:].clone()
        self.buf[:, -1] = frame

    def fill_masked(self, mask: torch.Tensor, frame: torch.Tensor) -> None:
        """Every slot of the envs where ``mask (N,)`` is True <- their row of ``frame (N, d)``."""
        torch.where(mask[:, None, None], frame[:, None], self.buf, out=self.buf)

    def flat(self) -> torch.Tensor:
        return self.buf.reshape(self.buf.shape[0], -1)
