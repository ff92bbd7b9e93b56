"""Tests of the batched torch centroidal controller against independent references.

References (in ``support.py``): a float64 dense KKT solve of [[Q, A^T], [A, 0]] (A from eq. 4
with I_c^-1) built with numpy, and MuJoCo C quantities (mj_jacSite, qfrc_bias, body inertias) of
the T1.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import torch
from support import (
    P,
    kkt_reference,
    mjc_case,
    random_cases,
    rel_err,
    run,
    srb_A_np,
    to_torch,
    torch_controller,
)

from hybridmimic_rl.control import (
    CentroidalParams,
    FCSContactMap,
    check_inputs,
    contact_state_from_labels,
    pd_torque,
)
from robots.t1.constants import NUM_JOINTS, T1_XML


@pytest.fixture(scope="module")
def cases():
    return random_cases(16)


@pytest.mark.parametrize("dtype,tol", [(torch.float64, 1e-9), (torch.float32, 1e-4)])
def test_matches_dense_kkt(cases, dtype, tol):
    ref = kkt_reference(cases)
    out = run(cases, dtype)
    assert out.F_star.dtype == dtype and out.u_ff.dtype == dtype
    assert rel_err(out.F_star, ref).max() < tol


def test_constraint_and_accel_command(cases):
    out = run(cases)
    xddot = P.K_vel() * (cases["xdot_cmd"] - cases["xdot"])
    np.testing.assert_allclose(out.xddot_cmd.numpy(), xddot, rtol=1e-12, atol=1e-12)
    for e in range(len(cases["m"])):
        A = srb_A_np(cases["m"][e], cases["I_c"][e], cases["r"][e])
        lhs = A @ out.F_star[e].reshape(12).numpy()
        np.testing.assert_allclose(lhs, xddot[e] - P.g_hat(), rtol=0, atol=1e-9)


def test_u_ff_formula_and_clip(cases):
    out = run(cases)
    F = out.F_star.reshape(-1, 12).numpy()
    for e in range(len(F)):
        Jt = cases["J"][e].reshape(12, -1).T  # stacked J^T (nv, 12)
        np.testing.assert_allclose(out.u_ff_raw[e].numpy(), (cases["H"][e] - Jt @ F[e])[6:], atol=1e-9)
    tau = np.array(P.tau_limit)
    np.testing.assert_array_equal(out.u_ff.numpy(), np.clip(out.u_ff_raw.numpy(), -tau, tau))


@pytest.mark.parametrize("dtype,tol", [(torch.float64, 1e-9), (torch.float32, 2e-4)])
def test_one_foot_off_carries_no_load(cases, dtype, tol):
    case = {k: v.copy() for k, v in cases.items()}
    case["w"][:, 0] = -10.0
    case["w"][:, 1] = 1.0
    ref = kkt_reference(case)
    F = run(case, dtype).F_star.double().numpy()
    assert rel_err(F.reshape(-1, 12), ref).max() < tol
    load = np.linalg.norm(F[:, 1], axis=-1)
    assert (np.linalg.norm(F[:, 0], axis=-1) < 5e-3 * load).all()
    xddot_z = P.K_vel()[2] * (case["xdot_cmd"][:, 2] - case["xdot"][:, 2])
    np.testing.assert_allclose(F[:, 1, 2], case["m"] * (xddot_z + P.gravity), rtol=2e-3)


@pytest.fixture(scope="module")
def standing():
    model = mujoco.MjModel.from_xml_path(str(T1_XML))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    case = {k: np.asarray(v)[None] for k, v in mjc_case(model, data).items()}
    case.update(xdot=np.zeros((1, 6)), xdot_cmd=np.zeros((1, 6)), u_ref=np.zeros((1, NUM_JOINTS)))
    return case


@pytest.mark.parametrize("w", [0.0, 1.0, 5.0])
@pytest.mark.parametrize("dtype,atol", [(torch.float64, 1e-8), (torch.float32, 2e-3)])
def test_standing_t1_holds_itself(standing, w, dtype, atol):
    case = dict(standing, w=np.full((1, 2), w))
    out = run(case, dtype)
    F = out.F_star[0].double().numpy()
    m = case["m"][0]
    assert abs(F[:, 2].sum() - m * P.gravity) < atol * m * P.gravity
    Jt = case["J"][0].reshape(12, -1).T
    Bu = np.concatenate([np.zeros(6), out.u_ff_raw[0].double().numpy()])
    residual = Bu + Jt @ F.reshape(12) - case["H"][0]
    assert np.abs(residual).max() < atol * np.abs(case["H"][0]).max()


def test_reference_torque_recovers_feasible_wrench(standing):
    # F0: any feasible wrench (the QP's answer to a random u_ref); u_ref = -J_a F0 must give F* ~ F0.
    rng = np.random.default_rng(3)
    case = dict(standing, w=np.full((1, 2), 5.0), u_ref=rng.normal(0, 5, (1, NUM_JOINTS)))
    F0 = kkt_reference(case)[0]
    Ja = case["J"][0].reshape(12, -1)[:, 6:].T
    case["u_ref"] = -(Ja @ F0)[None]
    F = run(case).F_star[0].reshape(12).numpy()
    err = np.linalg.norm(F - F0) / np.linalg.norm(F0)
    assert err < 1e-3
    # the contact cost's pull grows as w drops (e^-w K): w = 0 is much further from F0
    F_w0 = run(dict(case, w=np.zeros((1, 2)))).F_star[0].reshape(12).numpy()
    assert np.linalg.norm(F_w0 - F0) / np.linalg.norm(F0) > 10 * err


def test_no_rtc_switch(cases):
    p_off = CentroidalParams(use_rtc=False)
    out = run(cases, params=p_off)
    np.testing.assert_allclose(out.F_star.reshape(-1, 12).numpy(), kkt_reference(cases, p_off), rtol=1e-9)
    np.testing.assert_allclose(
        out.F_star.numpy(), run(cases, params=CentroidalParams(K_tau=0.0)).F_star.numpy()
    )
    # u_ref and J no longer change F* (Q = 2D); u_ff still uses J; xddot_cmd unchanged
    other = dict(cases, u_ref=cases["u_ref"] * -3.0, J=cases["J"] * 1.5)
    out2 = run(other, params=p_off)
    np.testing.assert_allclose(out2.F_star.numpy(), out.F_star.numpy(), rtol=1e-12, atol=1e-12)
    assert not np.allclose(out2.u_ff_raw.numpy(), out.u_ff_raw.numpy())
    np.testing.assert_array_equal(out.xddot_cmd.numpy(), run(cases).xddot_cmd.numpy())
    assert not np.allclose(out.F_star.numpy(), run(cases).F_star.numpy())


def test_fcs_labels_to_w(cases):
    labels = torch.tensor([[1.0, 0.0], [0.0, 0.0], [1.0, 1.0]])
    np.testing.assert_array_equal(contact_state_from_labels(labels).numpy(), [[1, 0], [0, 0], [1, 1]])
    custom = contact_state_from_labels(labels, FCSContactMap(w_contact=5.0, w_swing=-5.0))
    np.testing.assert_array_equal(custom.numpy(), [[5, -5], [-5, -5], [5, 5]])
    np.testing.assert_array_equal(contact_state_from_labels(labels.numpy()), [[1, 0], [0, 0], [1, 1]])
    # FCS only changes w: the controller output equals passing those w values directly
    lab = np.random.default_rng(1).integers(0, 2, (16, 2)).astype(float)
    w = contact_state_from_labels(torch.tensor(lab)).numpy()
    out = run(dict(cases, w=w))
    np.testing.assert_allclose(out.F_star.reshape(-1, 12).numpy(), kkt_reference(dict(cases, w=w)), rtol=1e-9)


def test_model_randomisation_hooks(cases):
    N = len(cases["m"])
    rng = np.random.default_rng(2)
    s_m, s_I, s_J = (rng.uniform(0.98, 1.02, N) for _ in range(3))
    dr = rng.uniform(-0.02, 0.02, (N, 2, 3))
    out = run(
        cases,
        mass_scale=torch.tensor(s_m),
        inertia_scale=torch.tensor(s_I),
        jac_scale=torch.tensor(s_J),
        r_offset=torch.tensor(dr),
    )
    manual = dict(
        cases,
        m=cases["m"] * s_m,
        I_c=cases["I_c"] * s_I[:, None, None],
        J=cases["J"] * s_J[:, None, None, None],
        r=cases["r"] + dr,
    )
    ref = run(manual)
    np.testing.assert_allclose(out.F_star.numpy(), ref.F_star.numpy(), rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(out.u_ff_raw.numpy(), ref.u_ff_raw.numpy(), rtol=1e-10, atol=1e-10)
    one = torch.ones(N, dtype=torch.float64)
    unit = run(cases, mass_scale=one, inertia_scale=one, jac_scale=one, r_offset=torch.zeros(N, 2, 3))
    np.testing.assert_allclose(unit.F_star.numpy(), run(cases).F_star.numpy(), rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_degenerate_systems_stay_finite(cases, dtype):
    N = len(cases["m"])
    bad = {k: v.copy() for k, v in cases.items()}
    bad["J"][:4] = 0.0  # no Jacobian at all
    bad["J"][4:8, 1] = bad["J"][4:8, 0]  # both feet with the same Jacobian (rank deficient)
    bad["J"][8:12] *= 1e4  # huge Jacobian: W-term dominates D by ~1e12
    bad["w"][:4] = 1e6
    bad["w"][4:8, 0] = -np.inf
    bad["w"][8:12] = 1e3
    bad["w"][12:, 1] = -1e9
    for params in (P, CentroidalParams(use_rtc=False), CentroidalParams(K_tau=1e8)):
        out = run(bad, dtype, params=params)
        for name in ("F_star", "u_ff", "u_ff_raw", "xddot_cmd"):
            assert torch.isfinite(getattr(out, name)).all(), (name, params)
        # the SRB constraint still holds wherever it can (the w clamp keeps Q SPD)
        for e in range(N):
            A = srb_A_np(bad["m"][e], bad["I_c"][e], bad["r"][e])
            b = out.xddot_cmd[e].double().numpy() - P.g_hat()
            res = A @ out.F_star[e].double().numpy().reshape(12) - b
            assert np.abs(res).max() < (1e-6 if dtype == torch.float64 else 2e-2) * np.abs(b).max()


def test_check_inputs_reports_env_ids(cases):
    t = to_torch(cases, torch.float32)
    assert check_inputs(**t).size == 0
    t["H"][3, 5] = float("nan")
    t["w"][7, 1] = float("inf")
    ids = check_inputs(raise_error=False, **t)
    np.testing.assert_array_equal(ids, [3, 7])
    with pytest.raises(ValueError, match=r"envs \[3, 7\].*H: envs \[3\].*w: envs \[7\]"):
        check_inputs(**t)
    np.testing.assert_array_equal(check_inputs(raise_error=False, H=cases["H"] * np.nan), np.arange(16))


@pytest.mark.parametrize(
    "name,shape,expected",
    [
        ("J", (16, 2, 6, 28), r"J has shape \(16, 2, 6, 28\), expected \(16, 2, 6, 29\)"),
        ("u_ref", (16, 22), r"u_ref has shape \(16, 22\), expected \(16, 23\)"),
        ("m", (16, 1), r"m has shape \(16, 1\), expected \(16,\)"),
        ("w", (15, 2), r"w has shape \(15, 2\), expected \(16, 2\)"),
    ],
)
def test_shape_errors_name_the_tensor(cases, name, shape, expected):
    t = to_torch(cases, torch.float64)
    t[name] = torch.zeros(shape, dtype=torch.float64)
    with pytest.raises(ValueError, match=expected):
        torch_controller(t, P)


def test_dtype_mismatch_and_bad_params(cases):
    t = to_torch(cases, torch.float64)
    t["w"] = t["w"].float()
    with pytest.raises(ValueError, match="w is torch.float32"):
        torch_controller(t, P)
    with pytest.raises(ValueError, match="tau_limit"):
        CentroidalParams(tau_limit=(1.0,) * 5)
    with pytest.raises(ValueError, match="K_lin"):
        CentroidalParams(K_lin=0.0)


def test_pd_torque_sign():
    q_cmd, q, qd = torch.tensor([1.0]), torch.tensor([0.5]), torch.tensor([2.0])
    assert pd_torque(q_cmd, q, qd, 10.0, 3.0).item() == pytest.approx(10 * 0.5 - 3 * 2.0)
