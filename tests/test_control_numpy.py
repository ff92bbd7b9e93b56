"""Single-robot numpy controller and MuJoCo C input extraction vs independent references."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import torch
from support import kkt_reference, mjc_case, np_controller, random_cases, to_torch, torch_controller

from hybridmimic_rl.control import CentroidalParams, controller_inputs_mjc
from robots.t1.constants import NUM_JOINTS, T1_XML

P = CentroidalParams()
KEYS = ("J", "H", "r", "m", "I_c", "xdot", "xdot_cmd", "u_ref", "w")


@pytest.fixture(scope="module")
def cases():
    return random_cases(6, seed=11)


@pytest.mark.parametrize("params", [P, CentroidalParams(use_rtc=False)])
def test_numpy_matches_kkt_and_torch(cases, params):
    ref = kkt_reference(cases, params)
    tor = torch_controller(to_torch(cases, torch.float64), params)
    for e in range(len(cases["m"])):
        out = np_controller({k: cases[k][e] for k in KEYS}, params)
        F = out.F_star.reshape(12)
        assert np.linalg.norm(F - ref[e]) / np.linalg.norm(ref[e]) < 1e-9
        np.testing.assert_allclose(out.u_ff, tor.u_ff[e].numpy(), rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(out.u_ff_raw, tor.u_ff_raw[e].numpy(), rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(out.xddot_cmd, tor.xddot_cmd[e].numpy(), rtol=1e-12, atol=1e-12)


def test_numpy_one_foot_off(cases):
    one = {k: cases[k][0].copy() for k in KEYS}
    one["w"] = np.array([-np.inf, 2.0])
    out = np_controller(one, P)
    assert np.linalg.norm(out.F_star[0]) < 5e-3 * np.linalg.norm(out.F_star[1])


def test_controller_inputs_from_mujoco():
    model = mujoco.MjModel.from_xml_path(str(T1_XML))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(4)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    data.qpos[3:7] = [0.9, 0.1, -0.2, 0.3]
    data.qpos[3:7] /= np.linalg.norm(data.qpos[3:7])
    data.qpos[7:] += rng.uniform(-0.3, 0.3, NUM_JOINTS)
    data.qvel[:] = rng.normal(0, 0.5, model.nv)
    mujoco.mj_forward(model, data)
    got = controller_inputs_mjc(model, data)
    ref = mjc_case(model, data)
    for k in ("J", "H", "r", "m", "I_c"):
        np.testing.assert_allclose(getattr(got, k), ref[k], rtol=1e-12, atol=1e-12)
    mujoco.mj_subtreeVel(model, data)
    np.testing.assert_allclose(got.xdot[:3], data.subtree_linvel[1], atol=1e-12)
    np.testing.assert_allclose(got.xdot[3:], data.xmat[1].reshape(3, 3) @ data.qvel[3:6], atol=1e-12)
    # I_c against MuJoCo's own angular momentum of a rigid rotation: L = I_c omega (world frame)
    R = data.xmat[1].reshape(3, 3)
    for axis in np.eye(3):
        data.qvel[:] = 0.0
        data.qvel[3:6] = R.T @ axis  # free-joint angular velocity is in the base frame
        mujoco.mj_forward(model, data)
        mujoco.mj_subtreeVel(model, data)
        np.testing.assert_allclose(got.I_c @ axis, data.subtree_angmom[1], rtol=1e-10, atol=1e-12)


def test_numpy_errors(cases):
    one = {k: cases[k][0].copy() for k in KEYS}
    with pytest.raises(ValueError, match=r"centroidal_np: J has shape \(2, 6, 28\), expected \(2, 6, 29\)"):
        np_controller(dict(one, J=one["J"][..., 1:]), P)
    one["xdot"][2] = np.nan
    with pytest.raises(ValueError, match="xdot contains NaN"):
        np_controller(one, P)
