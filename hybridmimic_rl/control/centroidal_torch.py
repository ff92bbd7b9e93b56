"""Batched torch reference of the HybridMimic centroidal controller (paper Sec. III-A, eqs. 4-12).

Per env, with ``F = [F_1; F_2]`` (12), ``J_a`` = the actuated rows (6..28) of the stacked J^T
(n x 12), ``W = K_tau diag(tau_limit^-2)`` and ``D = diag(e^{-w_i} K_lin I3, e^{-w_i} K_ang I3)``:

    xddot_cmd = K_vel (xdot_cmd - xdot)                                   (eq. 10)
    L(F) = ||u_ref + J_a F||^2_W + F^T D F = 1/2 F^T Q F + c^T F + const   (eq. 11)
    Q = 2 (J_a^T W J_a + D),  c = 2 J_a^T W u_ref
    F* = argmin L(F)  s.t.  A F = xddot_cmd - g_hat                       (eqs. 8, 12)
    u_ff = clip(-J_a F* + H[6:], +-tau_limit)                             (eq. 7, B^dagger = rows 6:)

Numerics (identical in the Warp kernel and the numpy path):

* The constraint is solved as ``G F = h`` with ``A = diag(I3/m, I_c^-1) G``,
  ``G = [[I, 0, I, 0], [[r_1]x, I, [r_2]x, I]]`` and ``h = [m b_lin; I_c b_ang]``,
  ``b = xddot_cmd - g_hat``. Both describe the same affine set, so eq. 12 gives the same F*,
  but G has O(1) entries and needs no I_c^-1.
* Q and M = G Q^-1 G^T are Jacobi-equilibrated (scaled to unit diagonal) before a Cholesky
  factorisation whose pivots are clamped to ``eps_reg``: with one foot at w = -10, cond(Q) ~ 1e7
  comes almost entirely from the diagonal and the scaled system is well conditioned.
* ``w`` is clamped to ``[w_min, w_max]``.
"""

from __future__ import annotations

import functools

import torch

from .params import N_F, CentroidalParams
from .types import ControllerCommand, ControllerNoise, ControllerOutput, ControllerState
from .validate import check_same_kind, check_shapes


@functools.lru_cache(maxsize=32)
def _param_tensors(
    params: CentroidalParams, device: torch.device, dtype: torch.dtype
) -> dict[str, torch.Tensor]:
    """Constant tensors of the parameters, cached per (params, device, dtype) (no per-call H2D copy)."""
    as_t = functools.partial(torch.as_tensor, device=device, dtype=dtype)
    return {
        "W": as_t(params.torque_weight()),
        "tau_limit": as_t(params.tau_limit),
        "K_vel": as_t(params.K_vel()),
        "K_contact": as_t(params.contact_weight()).repeat(2),
        "g_hat": as_t(params.g_hat()),
    }


def skew(v: torch.Tensor) -> torch.Tensor:
    """[v]x (..., 3, 3) such that [v]x u = v x u."""
    z = torch.zeros_like(v[..., 0])
    x, y, w = v[..., 0], v[..., 1], v[..., 2]
    return torch.stack(
        [torch.stack([z, -w, y], -1), torch.stack([w, z, -x], -1), torch.stack([-y, x, z], -1)], -2
    )


def srb_A(m: torch.Tensor, I_c: torch.Tensor, r: torch.Tensor) -> torch.Tensor:
    """SRB input matrix A = [A_1 A_2] (N, 6, 12), A_i = [[I/m, 0], [I_c^-1 [r_i]x, I_c^-1]] (eq. 4)."""
    N = m.shape[0]
    I_inv = torch.linalg.inv(I_c)
    eye = torch.eye(3, dtype=m.dtype, device=m.device).expand(N, 3, 3)
    blocks = []
    for i in range(2):
        top = torch.cat([eye / m[:, None, None], torch.zeros_like(eye)], -1)
        bot = torch.cat([I_inv @ skew(r[:, i]), I_inv], -1)
        blocks.append(torch.cat([top, bot], -2))
    return torch.cat(blocks, -1)


def constraint_G(r: torch.Tensor) -> torch.Tensor:
    """G (N, 6, 12) with A = diag(I3/m, I_c^-1) G: rows [sum F_lin; sum (F_ang + r_i x F_lin)]."""
    N = r.shape[0]
    eye = torch.eye(3, dtype=r.dtype, device=r.device).expand(N, 3, 3)
    zero = torch.zeros_like(eye)
    cols = [
        torch.cat([torch.cat([eye, zero], -1), torch.cat([skew(r[:, i]), eye], -1)], -2) for i in range(2)
    ]
    return torch.cat(cols, -1)


def cholesky_clamped(S: torch.Tensor, eps: float) -> torch.Tensor:
    """Lower Cholesky factor of a batch of unit-diagonal SPD matrices, pivots clamped to >= eps.

    A plain column (left-looking) Cholesky; clamping only acts on numerically singular systems,
    where it regularises the offending direction instead of producing NaN.
    """
    k = S.shape[-1]
    L = torch.zeros_like(S)
    for j in range(k):
        Lj = L[..., j, :j]
        d = torch.sqrt(torch.clamp(S[..., j, j] - (Lj * Lj).sum(-1), min=eps))
        L[..., j, j] = d
        if j + 1 < k:
            below = S[..., j + 1 :, j] - (L[..., j + 1 :, :j] @ Lj.unsqueeze(-1)).squeeze(-1)
            L[..., j + 1 :, j] = below / d.unsqueeze(-1)
    return L


def solve_equilibrated(Q: torch.Tensor, B: torch.Tensor, eps: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Solve Q X = B via (S Q S) Y = S B, X = S Y, S = diag(Q)^-1/2 (unit diagonal); returns (X, s)."""
    s = torch.rsqrt(torch.diagonal(Q, dim1=-2, dim2=-1))
    Qs = Q * s.unsqueeze(-1) * s.unsqueeze(-2)
    L = cholesky_clamped(Qs, eps)
    X = torch.cholesky_solve(B * s.unsqueeze(-1), L) * s.unsqueeze(-1)
    return X, s


def qp_matrices(
    J_a: torch.Tensor, u_ref: torch.Tensor, w: torch.Tensor, params: CentroidalParams
) -> tuple[torch.Tensor, torch.Tensor]:
    """Q (N, 12, 12) and c (N, 12) of eq. 11; ``J_a`` is (N, 12, n) (= actuated rows of J^T, transposed)."""
    p = _param_tensors(params, J_a.device, J_a.dtype)
    JW = J_a * p["W"]
    Q = 2.0 * (JW @ J_a.transpose(-1, -2))
    w_c = torch.clamp(w, params.w_min, params.w_max)
    D = torch.exp(-w_c).repeat_interleave(6, dim=-1) * p["K_contact"]
    Q = Q + torch.diag_embed(2.0 * D)
    c = 2.0 * (JW @ u_ref.unsqueeze(-1)).squeeze(-1)
    return Q, c


def solve_constrained_qp(
    Q: torch.Tensor, c: torch.Tensor, G: torch.Tensor, h: torch.Tensor, eps: float
) -> torch.Tensor:
    """F* = -Q^-1 c + Q^-1 G^T (G Q^-1 G^T)^-1 (h + G Q^-1 c) (eq. 12 with A -> G, b -> h)."""
    X, _ = solve_equilibrated(Q, torch.cat([G.transpose(-1, -2), c.unsqueeze(-1)], -1), eps)
    Z, z = X[..., :6], X[..., 6]
    M = G @ Z
    M = 0.5 * (M + M.transpose(-1, -2))
    rhs = h + (G @ z.unsqueeze(-1)).squeeze(-1)
    lam, _ = solve_equilibrated(M, rhs.unsqueeze(-1), eps)
    return -z + (Z @ lam).squeeze(-1)


def centroidal_torch(
    state: ControllerState,
    cmd: ControllerCommand,
    params: CentroidalParams,
    noise: ControllerNoise | None = None,
) -> ControllerOutput:
    """HybridMimic feed-forward torque (eqs. 7-12), batched over N envs; float32/float64 follow
    the inputs (shapes: :mod:`~hybridmimic_rl.control.types` with a leading N).

    ``noise`` (Table III's HybridMimic-input randomisation, the controller's model only; None:
    none) scales m, I_c and both feet's J (in the cost and in u_ff) and offsets the lever arms r.
    """
    tensors = {**state.as_dict(), **cmd.as_dict(), **(noise.as_dict() if noise is not None else {})}
    N = check_shapes("centroidal_torch", tensors)
    check_same_kind("centroidal_torch", tensors)
    J, m, I_c, r = state.J, state.m, state.I_c, state.r
    p = _param_tensors(params, J.device, J.dtype)

    J_a = J.reshape(N, N_F, -1)[:, :, 6:]  # (N, 12, n): J_a^T of the docstring
    if noise is not None:
        m = m * noise.mass_scale
        I_c = I_c * noise.inertia_scale[:, None, None]
        r = r + noise.r_offset
        J_a = J_a * noise.jac_scale[:, None, None]

    xddot_cmd = p["K_vel"] * (cmd.xdot_cmd - state.xdot)  # eq. 10
    b = xddot_cmd - p["g_hat"]
    h = torch.cat([m[:, None] * b[:, :3], (I_c @ b[:, 3:].unsqueeze(-1)).squeeze(-1)], -1)
    Q, c = qp_matrices(J_a, cmd.u_ref, cmd.w, params)
    F = solve_constrained_qp(Q, c, constraint_G(r), h, params.eps_reg)

    u_ff_raw = state.H[:, 6:] - (J_a.transpose(-1, -2) @ F.unsqueeze(-1)).squeeze(-1)  # eq. 7
    u_ff = torch.maximum(torch.minimum(u_ff_raw, p["tau_limit"]), -p["tau_limit"])
    return ControllerOutput(F_star=F.reshape(N, 2, 6), u_ff=u_ff, u_ff_raw=u_ff_raw, xddot_cmd=xddot_cmd)
