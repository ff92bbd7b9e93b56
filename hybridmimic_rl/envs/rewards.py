"""Reward terms (paper Table II), each a small function ``(env, **params) -> Tensor (N,)``; the
entries that name them, with weights and parameters, are ``RewardsCfg``'s fields (``config.py``).

Tracking terms are BeyondMimic's (Liao et al. 2025): ``r = exp(-eps / sigma^2)`` with ``eps`` a
squared error (Table II's caption writes ``e^{eps/sigma^2}``; the intended sign is negative).
Body terms compare the robot's bodies with the reference bodies *re-anchored* to the robot's
anchor (reference anchor moved onto the robot's anchor in x-y and heading, see
``commands.relative_reference_bodies``), averaged over the tracked bodies.

The env supplies (all ``(N, ...)`` tensors on its device): ``sim`` (backend views), ``ref``
(reference state at the current phase), ``ref_body_pos_rel`` / ``ref_body_quat_rel``,
``tracked_ids``, ``undesired_ids``, ``action`` / ``prev_action``, and for the hybrid variants the
last substep's controller outputs ``F_star (N,2,6)``, ``u_ff_raw``, ``xddot_cmd (N,6)``, the contact
state ``w (N,2)`` and ``xddot_sim (N,6)``.
"""

from __future__ import annotations

import torch

from hybridmimic_rl.math.quat import quat_error_magnitude

# ---------------------------------------------------------------- pure tensor functions


def exp_kernel(err_sq: torch.Tensor, sigma: float) -> torch.Tensor:
    """``exp(-eps / sigma^2)`` (Table II, sign as in BeyondMimic)."""
    return torch.exp(-err_sq / (sigma * sigma))


def pos_error_sq(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Squared distance over the last axis."""
    return torch.sum(torch.square(a - b), dim=-1)


def contact_state_penalty(w: torch.Tensor, w_sim: torch.Tensor) -> torch.Tensor:
    """``-sum_i (sigmoid(w_sim,i) - sigmoid(w_i))^2`` (paper Sec. III-B, contact state reward)."""
    return -torch.sum(torch.square(torch.sigmoid(w_sim) - torch.sigmoid(w)), dim=-1)


def contact_logits(normal_force: torch.Tensor, threshold: float, c: float) -> torch.Tensor:
    """``w_sim = +c`` where the foot normal force exceeds ``threshold`` else ``-c``."""
    return torch.where(
        normal_force > threshold, torch.full_like(normal_force, c), torch.full_like(normal_force, -c)
    )


def torque_limit_penalty(u_ff: torch.Tensor, tau_limit: torch.Tensor, alpha: float) -> torch.Tensor:
    """``-sum_j max(0, |u_FF,j| - alpha tau_limit,j)`` (paper Sec. III-B, torque limit reward)."""
    return -torch.sum(torch.clamp(u_ff.abs() - alpha * tau_limit, min=0.0), dim=-1)


def grf_reward(f_sim: torch.Tensor, f_star: torch.Tensor, sigma: float) -> torch.Tensor:
    """``exp(-sum_i ||F_sim,i - F*_i||^2 / sigma^2)`` over both feet's 6-D wrenches (GRF reward)."""
    return exp_kernel(torch.sum(torch.square(f_sim - f_star), dim=(-2, -1)), sigma)


# ---------------------------------------------------------------- env terms


def anchor_pos(env, sigma: float) -> torch.Tensor:
    """Global anchor position: ``exp(-||p_ref - p||^2 / sigma^2)`` (Table II, BeyondMimic)."""
    return exp_kernel(pos_error_sq(env.ref.body_pos_w[:, 0], env.sim.body_pos_w[:, 0]), sigma)


def anchor_ori(env, sigma: float) -> torch.Tensor:
    """Global anchor orientation: ``exp(-angle(R_ref, R)^2 / sigma^2)`` (Table II, BeyondMimic)."""
    ang = quat_error_magnitude(env.ref.body_quat_w[:, 0], env.sim.body_quat_w[:, 0])
    return exp_kernel(ang.square(), sigma)


def body_pos(env, sigma: float) -> torch.Tensor:
    """Body position relative to the anchor, mean over tracked bodies (Table II, BeyondMimic)."""
    ids = env.tracked_ids
    err = pos_error_sq(env.ref_body_pos_rel[:, ids], env.sim.body_pos_w[:, ids])
    return exp_kernel(err.mean(-1), sigma)


def body_ori(env, sigma: float) -> torch.Tensor:
    """Body orientation relative to the anchor heading, mean squared angle (Table II)."""
    ids = env.tracked_ids
    ang = quat_error_magnitude(env.ref_body_quat_rel[:, ids], env.sim.body_quat_w[:, ids])
    return exp_kernel(ang.square().mean(-1), sigma)


def body_lin_vel(env, sigma: float) -> torch.Tensor:
    """Body linear velocity (world frame), mean over tracked bodies (Table II, BeyondMimic)."""
    ids = env.tracked_ids
    err = pos_error_sq(env.ref.body_lin_vel_w[:, ids], env.sim.body_lin_vel_w[:, ids])
    return exp_kernel(err.mean(-1), sigma)


def body_ang_vel(env, sigma: float) -> torch.Tensor:
    """Body angular velocity (world frame), mean over tracked bodies (Table II, BeyondMimic)."""
    ids = env.tracked_ids
    err = pos_error_sq(env.ref.body_ang_vel_w[:, ids], env.sim.body_ang_vel_w[:, ids])
    return exp_kernel(err.mean(-1), sigma)


def action_rate(env) -> torch.Tensor:
    """L2 action rate ``||a_t - a_{t-1}||^2`` (Table II regularisation; negative weight)."""
    return torch.sum(torch.square(env.action - env.prev_action), dim=-1)


def undesired_contacts(env, threshold: float) -> torch.Tensor:
    """Number of non-foot bodies (``RewardsCfg.undesired_contact_bodies``) touching the ground with
    more than ``threshold`` N (negative weight)."""
    force = env.sim.body_contact_force[:, env.undesired_ids]
    return (force > threshold).float().sum(-1)


def grf(env, sigma: float) -> torch.Tensor:
    """GRF reward (Sec. III-B): ``F_sim`` = simulator foot wrench, ``F*`` = the QP's (last substep)."""
    return grf_reward(env.sim.foot_wrench, env.F_star, sigma)


def contact_state(env) -> torch.Tensor:
    """Contact state reward (Sec. III-B); ``w_sim = +-c`` from the foot normal force above the
    threshold (``RewardsCfg.contact_force_threshold`` / ``contact_logit``: ours, shared with the
    viewer)."""
    rc = env.cfg.rewards
    w_sim = contact_logits(env.sim.foot_normal_force, rc.contact_force_threshold, rc.contact_logit)
    return contact_state_penalty(env.w, w_sim)


def torque_limit(env, soft_ratio: float) -> torch.Tensor:
    """Torque limit reward (Sec. III-B) on the controller's unclipped ``u_FF`` (last substep);
    ``soft_ratio`` is the paper's alpha."""
    return torque_limit_penalty(env.u_ff_raw, env.tau_limit, soft_ratio)


def centroidal_acc_lin(env, sigma: float) -> torch.Tensor:
    """Centroidal acceleration (lin), ``exp(-||xdd_cmd - xdd_sim||^2 / sigma^2)`` (Sec. III-B)."""
    return exp_kernel(pos_error_sq(env.xddot_cmd[:, :3], env.xddot_sim[:, :3]), sigma)


def centroidal_acc_ang(env, sigma: float) -> torch.Tensor:
    """Centroidal acceleration (ang), as ``centroidal_acc_lin`` on the angular rows."""
    return exp_kernel(pos_error_sq(env.xddot_cmd[:, 3:], env.xddot_sim[:, 3:]), sigma)


def compute_rewards(env, terms: dict, scale: float) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """Weighted sum of the ``{name: RewardTerm}`` entries (each times ``scale``, the policy dt or 1);
    also each weighted term."""
    total = torch.zeros(env.num_envs, device=env.device)
    out: dict[str, torch.Tensor] = {}
    for name, term in terms.items():
        value = term.func(env, **term.params) * (term.weight * scale)
        out[name] = value
        total += value
    return total, out
