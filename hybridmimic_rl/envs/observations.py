"""Observation terms (paper Table I), each a small function ``(env) -> Tensor (N, dim)``; the
entries that name them (with their sizes and Table III noise) are the fields of
``PolicyObsCfg`` / ``CriticObsCfg`` (``config.py``), in frame order.

Actor group ``"policy"`` (one frame = the baseline observation, ``4 n + 6 = 98`` values)::

    [q_ref - q0 (n) | qd_ref (n) | v_B (3) | omega_B (3) | q - q0 (n) | qd (n)]

An opt-in actor term beyond Table I, ``ref_base_lin_vel_b`` (3: the reference trunk's velocity in
the robot's trunk frame), is declared but off (``ObsTerm.enabled``); enabled, it follows ``qd``.

Joint positions are relative to the default pose ``q0`` (an offset, as Isaac Lab's
``joint_pos_rel``); ``v_B``/``omega_B`` are the trunk's velocities in the trunk frame. The group is
the last ``history`` frames stacked oldest first: ``(N, history * 98)``; after a reset the
history is filled with the reset frame. Noise (Table III, uniform) is added to ``v_B``,
``omega_B``, ``q``, ``qd`` of the actor frame only.

Critic group ``"critic"``: per frame the noise-free baseline frame (98) followed by the privileged
terms (18 values)::

    [p_ref (3) | p (3) | R_ref[:, :2] (6) | R[:, :2] (6)]

positions relative to the env origin (each world is its own scene, origin 0); stacked like the
actor's, ``(N, history * 116)``. Two opt-in critic terms beyond Table I, ``ref_vel_w`` (6) and
``clip_phase`` (1), are declared but off; enabled, they follow ``R``. Table I: "the critic has
both the baseline and privileged observation"; a privileged critic reads clean values, so the
actor's Table III noise is not in its frames. The actor does not see this group
(``obs_groups = {"critic": ["critic"]}``).
"""

from __future__ import annotations

import torch

from hybridmimic_rl.math.quat import quat_apply_inverse, rot6d

from .terms import ObsTerm, terms_of

# ---------------------------------------------------------------- actor terms (Table I, baseline)


def q_ref(env) -> torch.Tensor:
    """Reference joint positions relative to the default pose."""
    return env.ref.joint_pos - env.default_joint_pos


def qd_ref(env) -> torch.Tensor:
    """Reference joint velocities."""
    return env.ref.joint_vel


def base_lin_vel_b(env) -> torch.Tensor:
    """Trunk linear velocity in the trunk frame (MuJoCo's free joint: ``qvel[:, :3]`` is world-frame)."""
    return quat_apply_inverse(env.sim.qpos[:, 3:7], env.sim.qvel[:, :3])


def base_ang_vel_b(env) -> torch.Tensor:
    """Trunk angular velocity in the trunk frame (the free joint's ``qvel[:, 3:6]``)."""
    return env.sim.qvel[:, 3:6]


def q(env) -> torch.Tensor:
    """Joint positions relative to the default pose."""
    return env.sim.qpos[:, 7:] - env.default_joint_pos


def qd(env) -> torch.Tensor:
    """Joint velocities."""
    return env.sim.qvel[:, 6:]


# ---------------------------------------------------------------- opt-in actor terms (not in Table I)


def ref_base_lin_vel_b(env) -> torch.Tensor:
    """The reference trunk's linear velocity in the robot's trunk frame: how fast, and which way,
    the reference travels. Not in the paper's Table I (off by default,
    ``env.observations.policy.ref_base_lin_vel_b.enabled=true``): with only joint references
    the actor cannot tell a forward jump from one in place (docs/RESULTS.md, "The jump pair")."""
    return quat_apply_inverse(env.sim.qpos[:, 3:7], env.ref.body_lin_vel_w[:, 0])


# ---------------------------------------------------------------- critic terms (Table I, privileged)


def p_ref(env) -> torch.Tensor:
    """Reference anchor position relative to the env origin."""
    return env.ref.body_pos_w[:, 0] - env.env_origin


def p(env) -> torch.Tensor:
    """Anchor position relative to the env origin."""
    return env.sim.body_pos_w[:, 0] - env.env_origin


def R_ref(env) -> torch.Tensor:
    """Reference anchor orientation, first two rotation-matrix columns."""
    return rot6d(env.ref.body_quat_w[:, 0])


def R(env) -> torch.Tensor:
    """Anchor orientation, first two rotation-matrix columns."""
    return rot6d(env.sim.body_quat_w[:, 0])


# ---------------------------------------------------------------- opt-in critic terms (not in Table I)


def ref_vel_w(env) -> torch.Tensor:
    """The reference trunk's world velocity ``[v; omega]`` (6). Not in Table I (off by default,
    ``env.observations.critic.ref_vel_w.enabled=true``): the Table I critic sees the robot's
    velocity but not the reference's, so it cannot tell a forward velocity that follows the
    reference from one that runs ahead of it (docs/results/xdot_sweep/FINDINGS.md: the critic's
    value falls with forward trunk velocity, and PPO's advantage pushes ``xdot_cmd`` backward)."""
    return torch.cat([env.ref.body_lin_vel_w[:, 0], env.ref.body_ang_vel_w[:, 0]], dim=-1)


def clip_phase(env) -> torch.Tensor:
    """The episode's place in its clip, ``phase_s / duration`` in [0, 1] (1). Not in Table I (off
    by default, ``env.observations.critic.clip_phase.enabled=true``): the value of a state depends
    on which part of the clip (a jump, a kneel) comes next."""
    dur = env.motion.durations[env.clip_idx]
    return (env.phase_s / dur).clamp(0.0, 1.0)[:, None]


# ---------------------------------------------------------------- groups


def frame(env, section) -> torch.Tensor:
    """One noise-free frame of an observation group: its terms concatenated in order."""
    return torch.cat([t.func(env) for t in terms_of(section, ObsTerm).values()], dim=-1)


def noise_half_width(section, device: torch.device) -> torch.Tensor:
    """Per-entry uniform noise half-width of one frame of a group (Table III; 0 where none)."""
    widths = [torch.full((t.dim,), float(t.noise)) for t in terms_of(section, ObsTerm).values()]
    return torch.cat(widths).to(device)


def add_uniform_noise(x: torch.Tensor, half_width: torch.Tensor, gen: torch.Generator | None) -> torch.Tensor:
    u = torch.rand(x.shape, device=x.device, generator=gen) * 2.0 - 1.0
    return x + u * half_width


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
