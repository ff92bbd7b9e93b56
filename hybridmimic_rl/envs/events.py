"""Domain randomisation events (paper Table III), each a small function; all off when
``EventsCfg.enabled`` is False (the ``-Play`` configs).

=====================  ==========================================================  ==========
Table III row          here                                                        when
=====================  ==========================================================  ==========
observation noise      ``observations.add_uniform_noise`` (actor group only)       every step
HybridMimic input      :func:`sample_controller_noise`: ``m, I_c, J`` times            every step
                       ``U(0.98, 1.02)``, ``r`` + ``U(-0.02, 0.02)`` m (controller model only)
initial joint pos      :func:`reset_state`: ``q_ref + U(-0.1, 0.1)``, clamped to limits  reset
body CoM offset        :func:`randomize_com`: ``U(-0.025, 0.025)`` m per axis (trunk)   startup
base velocity push     :func:`push_qvel`: every ``U(1, 3)`` s add BeyondMimic's            interval
                       velocity ``U(+-0.5, +-0.5, +-0.2)`` m/s, ``U(+-0.52, +-0.52, +-0.78)`` rad/s
foot friction          :func:`randomize_friction`: ``mu ~ U(0.3, 1.6)`` (BeyondMimic)   startup
=====================  ==========================================================  ==========

Table III writes the push row as "+(1.0, 3.0)"; in BeyondMimic that pair is the push interval in
seconds, and the velocity ranges are the ones listed above. The reset also applies BeyondMimic's
root pose / velocity perturbation (``EventsCfg.init_root_pose`` / ``init_root_vel``).
"""

from __future__ import annotations

import functools

import torch

from hybridmimic_rl.control import ControllerNoise
from hybridmimic_rl.math.quat import normalize, quat_apply_inverse, quat_from_euler_xyz, quat_mul
from robots.t1 import constants as C

from .commands import RefState
from .config import EventsCfg


@functools.lru_cache(maxsize=64)
def _bounds(lo: float | tuple[float, ...], hi: float | tuple[float, ...], device: str):
    """``(lo, hi - lo)`` as python floats (scalar bounds) or cached float32 device tensors: the draws
    run every env step, and a fresh ``as_tensor`` of config values is a host -> device copy each."""
    if isinstance(lo, float) and isinstance(hi, float):
        return lo, hi - lo
    lo_t = torch.tensor(lo, dtype=torch.float32, device=device)
    return lo_t, torch.tensor(hi, dtype=torch.float32, device=device) - lo_t


def _key(x) -> float | tuple[float, ...]:
    return float(x) if isinstance(x, (int, float)) else tuple(float(v) for v in x)


def uniform(lo, hi, shape, device, gen: torch.Generator | None) -> torch.Tensor:
    """``U(lo, hi)`` of ``shape``; ``lo``/``hi`` are numbers or per-last-axis sequences."""
    base, width = _bounds(_key(lo), _key(hi), str(torch.device(device)))
    return base + width * torch.rand(shape, device=device, generator=gen)


def symmetric(half, shape, device, gen) -> torch.Tensor:
    """``U(-half, half)``."""
    h = _key(half)
    return uniform(-h if isinstance(h, float) else tuple(-v for v in h), h, shape, device, gen)


def reference_qpos_qvel(ref: RefState) -> tuple[torch.Tensor, torch.Tensor]:
    """MuJoCo ``qpos``/``qvel`` of the reference (free joint: world linear, body angular velocity)."""
    root_quat = ref.body_quat_w[:, 0]
    qpos = torch.cat([ref.body_pos_w[:, 0], root_quat, ref.joint_pos], dim=-1)
    ang_b = quat_apply_inverse(root_quat, ref.body_ang_vel_w[:, 0])
    qvel = torch.cat([ref.body_lin_vel_w[:, 0], ang_b, ref.joint_vel], dim=-1)
    return qpos, qvel


def reset_state(
    ref: RefState, cfg: EventsCfg, joint_range: torch.Tensor, gen: torch.Generator | None
) -> tuple[torch.Tensor, torch.Tensor]:
    """Reference state initialisation (+ noise when enabled); ``joint_range (n, 2)``."""
    qpos, qvel = reference_qpos_qvel(ref)
    if not cfg.enabled:
        return qpos, qvel
    k, dev = qpos.shape[0], qpos.device
    d = symmetric(cfg.init_root_pose, (k, 6), dev, gen)
    qpos[:, :3] += d[:, :3]
    dq = quat_from_euler_xyz(d[:, 3], d[:, 4], d[:, 5])
    qpos[:, 3:7] = normalize(quat_mul(dq, qpos[:, 3:7]))
    qvel[:, :6] += symmetric(cfg.init_root_vel, (k, 6), dev, gen)
    q = qpos[:, 7:] + symmetric(cfg.init_joint_pos, (k, C.NUM_JOINTS), dev, gen)
    qpos[:, 7:] = torch.maximum(torch.minimum(q, joint_range[:, 1]), joint_range[:, 0])
    return qpos, qvel


def push_qvel(qvel: torch.Tensor, cfg: EventsCfg, gen) -> torch.Tensor:
    """Base velocity push: BeyondMimic's ``push_by_setting_velocity`` adds a uniform velocity."""
    out = qvel.clone()
    out[:, :6] += symmetric(cfg.push_vel, (qvel.shape[0], 6), qvel.device, gen)
    return out


def sample_push_interval(cfg: EventsCfg, k: int, device, gen) -> torch.Tensor:
    lo, hi = cfg.push_interval_s
    return uniform(lo, hi, (k,), device, gen)


def randomize_com(backend, cfg: EventsCfg, gen) -> torch.Tensor:
    """Startup CoM offset of ``cfg.com_bodies`` via ``backend.set_body_com``; returns the new ipos."""
    nw, dev = backend.nworld, backend.device
    ipos = backend.default_body_com.to(dev).float().expand(nw, -1, -1).clone()
    ids = [C.BODY_NAMES.index(b) for b in cfg.com_bodies]
    ipos[:, ids] += symmetric(cfg.com_offset, (nw, len(ids), 3), dev, gen)
    backend.set_body_com(torch.arange(nw, device=dev), ipos)
    return ipos


def randomize_friction(backend, cfg: EventsCfg, gen) -> torch.Tensor:
    nw, dev = backend.nworld, backend.device
    lo, hi = cfg.foot_friction
    mu = uniform(lo, hi, (nw,), dev, gen)
    backend.set_foot_friction(torch.arange(nw, device=dev), mu)
    return mu


def sample_controller_noise(noise: ControllerNoise, cfg: EventsCfg, gen) -> None:
    """HybridMimic-input DR (Table III), resampled in place (persistent buffers, so a captured
    substep hook sees the new values): ``m, I_c, J`` multipliers and the lever-arm offset."""
    N, dev = noise.mass_scale.shape[0], noise.mass_scale.device
    noise.mass_scale.copy_(1.0 + symmetric(cfg.ctrl_mass, (N,), dev, gen))
    noise.inertia_scale.copy_(1.0 + symmetric(cfg.ctrl_inertia, (N,), dev, gen))
    noise.jac_scale.copy_(1.0 + symmetric(cfg.ctrl_jacobian, (N,), dev, gen))
    noise.r_offset.copy_(symmetric(cfg.ctrl_r_offset, (N, 2, 3), dev, gen))
