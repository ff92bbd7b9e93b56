"""Termination terms: BeyondMimic's early terminations, time-out, physics failure.

Each is a pure function of tensors returning a bool ``(N,)``; the early terminations also have an
env term ``(env, threshold) -> (N,)`` that ``TerminationsCfg``'s entries name. Early terminations
(BeyondMimic):

* anchor height: ``|z_anchor - z_anchor,ref| > 0.25`` m
* anchor orientation: ``|g_z - g_z,ref| > 0.8`` with ``g`` the gravity direction projected into
  the anchor frame (BeyondMimic compares the z components)
* end-effector height: any of the feet/hands has ``|z - z_ref| > 0.25`` m

Time-out (not a failure for the value bootstrap): the clip's end or the 10 s episode limit.
Physics failure: any non-finite or exploded (``|qvel| >`` limit) world, or one the backend's
``check()`` reports; such worlds are reset and their observations never carry NaN.
"""

from __future__ import annotations

import torch

from hybridmimic_rl.math.quat import projected_gravity


def anchor_height(ref_anchor_pos: torch.Tensor, anchor_pos: torch.Tensor, threshold: float) -> torch.Tensor:
    return (ref_anchor_pos[:, 2] - anchor_pos[:, 2]).abs() > threshold


def anchor_orientation(
    ref_anchor_quat: torch.Tensor, anchor_quat: torch.Tensor, threshold: float
) -> torch.Tensor:
    g_ref = projected_gravity(ref_anchor_quat)
    g = projected_gravity(anchor_quat)
    return (g_ref[:, 2] - g[:, 2]).abs() > threshold


def ee_height(ref_ee_pos: torch.Tensor, ee_pos: torch.Tensor, threshold: float) -> torch.Tensor:
    """``ref_ee_pos``, ``ee_pos``: ``(N, k, 3)``."""
    return ((ref_ee_pos[..., 2] - ee_pos[..., 2]).abs() > threshold).any(-1)


def physics_failure(qpos: torch.Tensor, qvel: torch.Tensor, max_abs_qvel: float) -> torch.Tensor:
    finite = torch.isfinite(qpos).all(-1) & torch.isfinite(qvel).all(-1)
    return ~finite | (qvel.abs().amax(-1) > max_abs_qvel)


def time_out(
    episode_length: torch.Tensor,
    max_episode_length: int,
    phase_s: torch.Tensor,
    clip_duration: float,
    dt: float,
) -> torch.Tensor:
    """Episode limit reached, or the next phase would run past the clip's last frame."""
    return (episode_length >= max_episode_length) | (phase_s + 0.5 * dt > clip_duration)


# ---------------------------------------------------------------- env terms (TerminationsCfg entries)


def anchor_height_term(env, threshold: float) -> torch.Tensor:
    """The anchor (trunk) is more than ``threshold`` m above or below the reference anchor."""
    return anchor_height(env.ref.body_pos_w[:, 0], env.sim.body_pos_w[:, 0], threshold)


def anchor_ori_term(env, threshold: float) -> torch.Tensor:
    """The anchor's projected gravity z differs from the reference's by more than ``threshold``."""
    return anchor_orientation(env.ref.body_quat_w[:, 0], env.sim.body_quat_w[:, 0], threshold)


def ee_height_term(env, threshold: float) -> torch.Tensor:
    """A foot or hand (``TerminationsCfg.ee_bodies``) is more than ``threshold`` m off its reference
    height."""
    ids = env.ee_ids
    return ee_height(env.ref.body_pos_w[:, ids], env.sim.body_pos_w[:, ids], threshold)
