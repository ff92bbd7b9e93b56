"""Batched rotation helpers (torch; quaternions ``wxyz`` as MuJoCo); numpy twins of the same names
in :mod:`hybridmimic_rl.math.quat_np` (tests check one against the other)."""

from __future__ import annotations

import torch


def quat_conj(q: torch.Tensor) -> torch.Tensor:
    """Conjugate (= inverse of a unit quaternion), ``(..., 4)``."""
    return torch.cat([q[..., :1], -q[..., 1:]], dim=-1)


def quat_mul(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Hamilton product ``a * b``, ``(..., 4)``: ``[a_w b_w - a_v.b_v, a_w b_v + b_w a_v + a_v x b_v]``
    (vector form: ~10 kernels instead of ~30 for the component form)."""
    aw, av = a[..., :1], a[..., 1:]
    bw, bv = b[..., :1], b[..., 1:]
    w = aw * bw - (av * bv).sum(-1, keepdim=True)
    v = aw * bv + bw * av + torch.linalg.cross(av, bv, dim=-1)
    return torch.cat([w, v], dim=-1)


def quat_apply(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate ``v (..., 3)`` by the unit quaternion ``q (..., 4)``: ``R(q) v``."""
    w, xyz = q[..., :1], q[..., 1:]
    t = 2.0 * torch.linalg.cross(xyz, v, dim=-1)
    return v + w * t + torch.linalg.cross(xyz, t, dim=-1)


def quat_apply_inverse(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """``R(q)^T v`` (world vector into the body frame)."""
    return quat_apply(quat_conj(q), v)


def quat_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """Rotation matrix ``(..., 3, 3)`` of a unit quaternion: its columns are ``R(q) e_i``, rotated
    with :func:`quat_apply` in one batched call (~10 kernels instead of ~40 for the 9-entry form)."""
    eye = torch.eye(3, dtype=q.dtype, device=q.device)
    cols = quat_apply(q.unsqueeze(-2).expand(q.shape[:-1] + (3, 4)), eye.expand(q.shape[:-1] + (3, 3)))
    return cols.transpose(-1, -2)


def rot6d(q: torch.Tensor) -> torch.Tensor:
    """First two columns of the rotation matrix, ``(..., 6)`` = [R[:,0]; R[:,1]] (Table I)."""
    m = quat_to_matrix(q)
    return torch.cat([m[..., :, 0], m[..., :, 1]], dim=-1)


def yaw_quat(q: torch.Tensor) -> torch.Tensor:
    """The heading (rotation about world z) part of ``q``."""
    w, x, y, z = q.unbind(-1)
    yaw = torch.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    zero = torch.zeros_like(yaw)
    return torch.stack([torch.cos(yaw / 2), zero, zero, torch.sin(yaw / 2)], dim=-1)


def quat_error_magnitude(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Geodesic angle (rad, in [0, pi]) between two unit quaternions, ``(...)``."""
    d = quat_mul(quat_conj(b), a)
    vn = torch.linalg.norm(d[..., 1:], dim=-1)
    return 2.0 * torch.atan2(vn, d[..., 0].abs())


def quat_from_euler_xyz(roll: torch.Tensor, pitch: torch.Tensor, yaw: torch.Tensor) -> torch.Tensor:
    """Quaternion of the intrinsic z-y-x (yaw, pitch, roll) rotation, ``wxyz``."""
    cr, sr = torch.cos(roll / 2), torch.sin(roll / 2)
    cp, sp = torch.cos(pitch / 2), torch.sin(pitch / 2)
    cy, sy = torch.cos(yaw / 2), torch.sin(yaw / 2)
    return torch.stack(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ],
        dim=-1,
    )


def normalize(q: torch.Tensor) -> torch.Tensor:
    return q / torch.linalg.norm(q, dim=-1, keepdim=True).clamp_min(1e-9)


def projected_gravity(q: torch.Tensor) -> torch.Tensor:
    """World gravity direction (0, 0, -1) in the body frame of ``q`` (the constant is written by
    ``fill_``: no tensor made from host data, so a CUDA-graph capture has nothing to freeze)."""
    g = torch.zeros(q.shape[:-1] + (3,), dtype=q.dtype, device=q.device)
    g[..., 2].fill_(-1.0)
    return quat_apply_inverse(q, g)
