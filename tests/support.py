"""Helpers shared by the test modules (no test module imports another): independent references
for the centroidal controller (float64 dense KKT solves, MuJoCo C model terms) and adapters from
a flat ``{name: array}`` case to the controller's typed inputs."""

from __future__ import annotations

import mujoco
import numpy as np
import torch

from hybridmimic_rl.control import (
    CentroidalParams,
    ControllerCommand,
    ControllerNoise,
    ControllerOutput,
    ControllerState,
    centroidal_np,
    centroidal_torch,
)
from robots.t1.constants import FOOT_SITES, NUM_JOINTS, T1_XML

P = CentroidalParams()


def skew_np(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def mjc_case(model, data):
    """Controller inputs of one MuJoCo state, computed directly from MuJoCo C."""
    mujoco.mj_forward(model, data)
    J = np.zeros((2, 6, model.nv))
    for i, s in enumerate(FOOT_SITES):
        mujoco.mj_jacSite(model, data, J[i, :3], J[i, 3:], model.site(s).id)
    m = float(model.body_mass[1:].sum())
    com = (model.body_mass[1:, None] * data.xipos[1:]).sum(0) / m
    I_c = np.zeros((3, 3))
    for b in range(1, model.nbody):
        R = data.ximat[b].reshape(3, 3)
        d = data.xipos[b] - com
        I_c += R @ np.diag(model.body_inertia[b]) @ R.T + model.body_mass[b] * (
            d @ d * np.eye(3) - np.outer(d, d)
        )
    r = np.stack([data.site_xpos[model.site(s).id] - com for s in FOOT_SITES])
    return dict(J=J, H=data.qfrc_bias.copy(), r=r, m=m, I_c=I_c)


def random_cases(N, seed=0, w_range=(-3.0, 3.0)):
    """N random T1 states near the home pose with random commands (float64 numpy dict)."""
    model = mujoco.MjModel.from_xml_path(str(T1_XML))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(N):
        mujoco.mj_resetDataKeyframe(model, data, 0)
        data.qpos[7:] += rng.uniform(-0.2, 0.2, NUM_JOINTS)
        data.qvel[:] = rng.normal(0, 0.3, model.nv)
        rows.append(mjc_case(model, data))
    out = {k: np.array([row[k] for row in rows]) for k in rows[0]}
    out["xdot"] = rng.normal(0, 0.3, (N, 6))
    out["xdot_cmd"] = rng.normal(0, 0.3, (N, 6))
    out["u_ref"] = rng.normal(0, 5.0, (N, NUM_JOINTS))
    out["w"] = rng.uniform(*w_range, (N, 2))
    return out


def srb_A_np(m, I_c, r):
    I_inv = np.linalg.inv(I_c)
    return np.hstack(
        [np.block([[np.eye(3) / m, np.zeros((3, 3))], [I_inv @ skew_np(ri), I_inv]]) for ri in r]
    )


def kkt_reference(case, params=P):
    """F* (N, 12) from a float64 dense KKT solve, one env at a time."""
    W = params.torque_weight()
    Kc = np.tile(params.contact_weight(), 2)
    F = []
    for e in range(case["m"].shape[0]):
        Ja = case["J"][e].reshape(12, -1)[:, 6:].T
        w = np.clip(case["w"][e], params.w_min, params.w_max)
        Q = 2 * (Ja.T @ np.diag(W) @ Ja + np.diag(np.repeat(np.exp(-w), 6) * Kc))
        c = 2 * Ja.T @ (W * case["u_ref"][e])
        b = params.K_vel() * (case["xdot_cmd"][e] - case["xdot"][e]) - params.g_hat()
        A = srb_A_np(case["m"][e], case["I_c"][e], case["r"][e])
        K = np.block([[Q, A.T], [A, np.zeros((6, 6))]])
        F.append(np.linalg.solve(K, np.concatenate([-c, b]))[:12])
    return np.array(F)


def to_torch(case, dtype):
    return {k: torch.as_tensor(v, dtype=dtype) for k, v in case.items()}


def split_inputs(d: dict) -> tuple[ControllerState, ControllerCommand, ControllerNoise | None]:
    """A flat case (``J, H, r, m, I_c, xdot, xdot_cmd, u_ref, w`` [+ ``q_cmd``] [+ noise]) as the
    controller's typed inputs; the noise only if the case has ``mass_scale``."""
    noise = ControllerNoise.from_dict(d) if "mass_scale" in d else None
    return ControllerState.from_dict(d), ControllerCommand.from_dict(d), noise


def torch_controller(d: dict, params: CentroidalParams = P) -> ControllerOutput:
    """``centroidal_torch`` on a flat case of torch tensors."""
    state, cmd, noise = split_inputs(d)
    return centroidal_torch(state, cmd, params, noise)


def np_controller(d: dict, params: CentroidalParams = P) -> ControllerOutput:
    """``centroidal_np`` on a flat case of one robot's numpy arrays."""
    state, cmd, _ = split_inputs(d)
    return centroidal_np(state, cmd, params)


def warp_launch(ctl, d: dict, **pd) -> None:
    """``CentroidalWarp.launch`` on a flat case of tensors / wp.arrays (+ ``q_cmd``, noise);
    ``pd``: the PD-sum arguments (``qpos, qvel, ctrl, clip_ctrl, ctrl_copy``)."""
    state, cmd, noise = split_inputs(d)
    ctl.launch(state, cmd, noise, **pd)


def run(case, dtype=torch.float64, params=P, **kw):
    """``centroidal_torch`` on a numpy case (+ extra inputs ``kw``, e.g. the noise) as ``dtype``."""
    return torch_controller({**to_torch(case, dtype), **to_torch(kw, dtype)}, params)


def rel_err(F, ref):
    F = np.asarray(F, dtype=np.float64).reshape(ref.shape)
    return np.linalg.norm(F - ref, axis=-1) / np.linalg.norm(ref, axis=-1)
