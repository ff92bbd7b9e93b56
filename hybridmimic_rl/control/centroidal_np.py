"""Single-robot numpy centroidal controller (deployment, MuJoCo C evaluation); paper eqs. 4-12.

Same maths and numerics as ``centroidal_torch`` (G-form constraint, Jacobi equilibration,
clamped-pivot Cholesky), float64. ``controller_inputs_mjc`` reads the controller inputs of one
robot from MuJoCo C.
"""

from __future__ import annotations

import mujoco
import numpy as np

from robots.t1.constants import FOOT_SITES

from .params import N_F, CentroidalParams
from .types import ControllerCommand, ControllerOutput, ControllerState
from .validate import INPUT_SHAPES


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _cholesky_clamped(S: np.ndarray, eps: float) -> np.ndarray:
    k = S.shape[0]
    L = np.zeros_like(S)
    for j in range(k):
        Lj = L[j, :j]
        L[j, j] = np.sqrt(max(S[j, j] - Lj @ Lj, eps))
        L[j + 1 :, j] = (S[j + 1 :, j] - L[j + 1 :, :j] @ Lj) / L[j, j]
    return L


def _solve_equilibrated(Q: np.ndarray, B: np.ndarray, eps: float) -> np.ndarray:
    """Solve Q X = B via (S Q S) Y = S B, X = S Y with S = diag(Q)^-1/2 (clamped Cholesky)."""
    s = 1.0 / np.sqrt(np.diag(Q))
    L = _cholesky_clamped(Q * s[:, None] * s[None, :], eps)
    Y = np.linalg.solve(L, B * s[:, None])  # small dense triangular solves
    return np.linalg.solve(L.T, Y) * s[:, None]


def centroidal_np(
    state: ControllerState, cmd: ControllerCommand, params: CentroidalParams
) -> ControllerOutput:
    """u_ff for one robot (eqs. 7-12); numpy arrays of the :mod:`~hybridmimic_rl.control.types`
    shapes (no leading N), float64."""
    arrays = {**state.as_dict(), "xdot_cmd": cmd.xdot_cmd, "u_ref": cmd.u_ref, "w": cmd.w}
    arrays = {k: np.asarray(v, dtype=np.float64) for k, v in arrays.items()}
    for name, a in arrays.items():
        if a.shape != INPUT_SHAPES[name]:
            raise ValueError(f"centroidal_np: {name} has shape {a.shape}, expected {INPUT_SHAPES[name]}")
        bad = np.isnan(a) if name == "w" else ~np.isfinite(a)  # +-inf contact states are clamped
        if bad.any():
            raise ValueError(f"centroidal_np: {name} contains NaN/Inf: {a}")
    J, H, r, m, I_c = (arrays[k] for k in ("J", "H", "r", "m", "I_c"))
    J_a = J.reshape(N_F, -1)[:, 6:]  # (12, n) = (actuated rows of J^T)^T

    xddot_cmd = params.K_vel() * (arrays["xdot_cmd"] - arrays["xdot"])  # eq. 10
    b = xddot_cmd - params.g_hat()
    h = np.concatenate([m * b[:3], I_c @ b[3:]])
    G = np.hstack([np.block([[np.eye(3), np.zeros((3, 3))], [_skew(ri), np.eye(3)]]) for ri in r])

    W = params.torque_weight()
    w_c = np.clip(arrays["w"], params.w_min, params.w_max)
    D = np.repeat(np.exp(-w_c), 6) * np.tile(params.contact_weight(), 2)
    Q = 2.0 * ((J_a * W) @ J_a.T + np.diag(D))  # eq. 11
    c = 2.0 * (J_a * W) @ arrays["u_ref"]

    X = _solve_equilibrated(Q, np.column_stack([G.T, c]), params.eps_reg)  # eq. 12
    Z, z = X[:, :6], X[:, 6]
    M = G @ Z
    lam = _solve_equilibrated(0.5 * (M + M.T), (h + G @ z)[:, None], params.eps_reg)[:, 0]
    F = -z + Z @ lam

    u_ff_raw = H[6:] - J_a.T @ F  # eq. 7
    tau = np.asarray(params.tau_limit)
    return ControllerOutput(F.reshape(2, 6), np.clip(u_ff_raw, -tau, tau), u_ff_raw, xddot_cmd)


def controller_inputs_mjc(
    model: mujoco.MjModel, data: mujoco.MjData, foot_sites: tuple[str, str] = FOOT_SITES
) -> ControllerState:
    """J, H, r, m, I_c, xdot of one robot from MuJoCo C (call after mj_forward or mj_step1).

    J: [jacp; jacr] at the sole sites (world frame); H = qfrc_bias; r = site - CoM;
    m, CoM, I_c over all bodies (I_c about the CoM, world frame);
    xdot = [CoM velocity; trunk angular velocity in the world frame].
    """
    J = np.zeros((2, 6, model.nv))
    site_ids = [model.site(s).id for s in foot_sites]
    for i, sid in enumerate(site_ids):
        mujoco.mj_jacSite(model, data, J[i, :3], J[i, 3:], sid)
    mass = model.body_mass[1:]
    m = float(mass.sum())
    com = (mass[:, None] * data.xipos[1:]).sum(0) / m
    I_c = np.zeros((3, 3))
    for b in range(1, model.nbody):
        R = data.ximat[b].reshape(3, 3)
        d = data.xipos[b] - com
        I_c += R @ np.diag(model.body_inertia[b]) @ R.T + model.body_mass[b] * (
            d @ d * np.eye(3) - np.outer(d, d)
        )
    jac_com = np.zeros((3, model.nv))
    mujoco.mj_jacSubtreeCom(model, data, jac_com, 1)
    base_ang_w = data.xmat[1].reshape(3, 3) @ data.qvel[3:6]
    return ControllerState(
        J=J,
        H=data.qfrc_bias.copy(),
        r=np.stack([data.site_xpos[sid] - com for sid in site_ids]),
        m=m,
        I_c=I_c,
        xdot=np.concatenate([jac_com @ data.qvel, base_ang_w]),
    )
