"""Warp kernels (Warp's cpu device; both layouts, split and fused) vs the float64 dense KKT
reference and the torch path."""

from __future__ import annotations

import numpy as np
import pytest
import torch

wp = pytest.importorskip("warp")

from support import kkt_reference, mjc_case, random_cases, rel_err, to_torch, torch_controller, warp_launch  # noqa: E402

from hybridmimic_rl.control import CentroidalParams, pd_torque  # noqa: E402
from robots.t1.constants import KD_HYBRID, KP_HYBRID, NUM_JOINTS  # noqa: E402

P = CentroidalParams()
N = 8


@pytest.fixture(scope="module", params=["split", "split_rhs", "fused"])
def ctl(request):
    """Compiles the kernels once per module (first compile ~10-60 s on CPU, then cached)."""
    from hybridmimic_rl.control.centroidal_warp import CentroidalWarp

    wp.init()
    return CentroidalWarp(N, P, "cpu", K_P=KP_HYBRID, K_D=KD_HYBRID, layout=request.param)


@pytest.fixture(scope="module")
def cases():
    return random_cases(N, seed=5)


PD_KEYS = ("qpos", "qvel", "ctrl", "clip_ctrl", "ctrl_copy")


def launch(ctl, case, **kw):
    """Launch on a numpy case (+ ``kw``: extra inputs such as noise or q_cmd, and PD-sum args)."""
    pd = {k: kw.pop(k) for k in PD_KEYS if k in kw}
    warp_launch(ctl, {**to_torch(case, torch.float32), **kw}, **pd)
    wp.synchronize_device(ctl.device)
    return {k: v.clone() for k, v in vars(ctl.out()).items()}


def test_matches_kkt_and_torch(ctl, cases):
    out = launch(ctl, cases)
    assert rel_err(out["F_star"].numpy().reshape(N, 12), kkt_reference(cases)).max() < 1e-4
    ref = torch_controller(to_torch(cases, torch.float64), P)
    for name in ("u_ff", "u_ff_raw", "xddot_cmd"):
        np.testing.assert_allclose(
            out[name].double().numpy(), getattr(ref, name).numpy(), rtol=1e-4, atol=2e-3
        )


def test_one_foot_off_and_no_rtc(ctl, cases):
    case = {k: v.copy() for k, v in cases.items()}
    case["w"][:, 0] = -10.0
    out = launch(ctl, case)
    F = out["F_star"].double().numpy()
    assert rel_err(F.reshape(N, 12), kkt_reference(case)).max() < 2e-4
    assert (np.linalg.norm(F[:, 0], axis=-1) < 5e-3 * np.linalg.norm(F[:, 1], axis=-1)).all()
    from hybridmimic_rl.control.centroidal_warp import CentroidalWarp

    p_off = CentroidalParams(use_rtc=False)
    out_off = CentroidalWarp(N, p_off, "cpu", layout=ctl.layout)
    warp_launch(out_off, to_torch(cases, torch.float32))
    F_off = out_off.out().F_star.double().numpy().reshape(N, 12)
    assert rel_err(F_off, kkt_reference(cases, p_off)).max() < 1e-4


def test_randomisation_hooks_match_torch(ctl, cases):
    rng = np.random.default_rng(0)
    dr = dict(
        mass_scale=rng.uniform(0.98, 1.02, N),
        inertia_scale=rng.uniform(0.98, 1.02, N),
        jac_scale=rng.uniform(0.98, 1.02, N),
        r_offset=rng.uniform(-0.02, 0.02, (N, 2, 3)),
    )
    out = launch(ctl, cases, **to_torch(dr, torch.float32))
    ref = torch_controller({**to_torch(cases, torch.float64), **to_torch(dr, torch.float64)}, P)
    np.testing.assert_allclose(out["F_star"].double().numpy(), ref.F_star.numpy(), rtol=1e-4, atol=2e-3)
    np.testing.assert_allclose(out["u_ff_raw"].double().numpy(), ref.u_ff_raw.numpy(), rtol=1e-4, atol=2e-3)


def test_standing_t1(ctl):
    import mujoco

    from robots.t1.constants import T1_XML

    model = mujoco.MjModel.from_xml_path(str(T1_XML))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    one = mjc_case(model, data)
    case = {k: np.repeat(np.asarray(v)[None], N, 0) for k, v in one.items()}
    case.update(
        xdot=np.zeros((N, 6)),
        xdot_cmd=np.zeros((N, 6)),
        u_ref=np.zeros((N, NUM_JOINTS)),
        w=np.linspace(-1, 5, 2 * N).reshape(N, 2),
    )
    out = launch(ctl, case)
    F = out["F_star"].double().numpy()
    np.testing.assert_allclose(F[:, :, 2].sum(1), one["m"] * P.gravity, rtol=2e-5)
    Jt = one["J"].reshape(12, -1).T
    for e in range(N):
        Bu = np.concatenate([np.zeros(6), out["u_ff_raw"][e].double().numpy()])
        res = Bu + Jt @ F[e].reshape(12) - one["H"]
        assert np.abs(res).max() < 2e-3 * np.abs(one["H"]).max()


def test_fused_pd_sum_and_warp_arrays(ctl, cases):
    rng = np.random.default_rng(1)
    qpos = torch.tensor(rng.normal(0, 0.3, (N, NUM_JOINTS + 7)), dtype=torch.float32)
    qvel = torch.tensor(rng.normal(0, 1.0, (N, NUM_JOINTS + 6)), dtype=torch.float32)
    q_cmd = torch.tensor(rng.normal(0, 0.3, (N, NUM_JOINTS)), dtype=torch.float32)
    ctrl = torch.full((N, NUM_JOINTS), float("nan"))
    out = launch(ctl, cases, q_cmd=q_cmd, qpos=qpos, qvel=qvel, ctrl=ctrl)
    kp, kd = torch.tensor(KP_HYBRID, dtype=torch.float32), torch.tensor(KD_HYBRID, dtype=torch.float32)
    expected = out["u_ff"] + pd_torque(q_cmd, qpos[:, 7:], qvel[:, 6:], kp, kd)
    torch.testing.assert_close(ctrl, expected, rtol=1e-5, atol=1e-4)
    # clip_ctrl clips the sum to the torque limits and ctrl_copy receives the same values
    clipped, copy = torch.zeros(N, NUM_JOINTS), torch.zeros(N, NUM_JOINTS)
    launch(ctl, cases, q_cmd=q_cmd, qpos=qpos, qvel=qvel, ctrl=clipped, clip_ctrl=True, ctrl_copy=copy)
    tl = torch.tensor(P.tau_limit, dtype=torch.float32)
    torch.testing.assert_close(clipped, torch.maximum(torch.minimum(expected, tl), -tl), rtol=1e-5, atol=1e-4)
    assert torch.equal(copy, clipped)
    # wp.array inputs give the same result as torch tensors
    wp_in = {
        k: wp.array(np.asarray(v, dtype=np.float32), dtype=wp.float32, device="cpu") for k, v in cases.items()
    }
    warp_launch(ctl, wp_in)
    torch.testing.assert_close(ctl.out().F_star, out["F_star"], rtol=0, atol=0)


def test_degenerate_inputs_stay_finite(ctl, cases):
    bad = {k: v.copy() for k, v in cases.items()}
    bad["J"][:2] = 0.0
    bad["J"][2:4, 1] = bad["J"][2:4, 0]
    bad["w"][:2] = 1e6
    bad["w"][2:4, 0] = -np.inf
    bad["w"][4:, 1] = 1e9
    out = launch(ctl, bad)
    for name, v in out.items():
        assert torch.isfinite(v).all(), name


def test_launch_errors(ctl, cases):
    t = to_torch(cases, torch.float32)
    with pytest.raises(ValueError, match=r"u_ref has shape \(8, 22\), expected \(8, 23\)"):
        warp_launch(ctl, dict(t, u_ref=torch.zeros(N, 22)))
    with pytest.raises(ValueError, match="H must be float32"):
        warp_launch(ctl, dict(t, H=t["H"].double()))
    with pytest.raises(ValueError, match="pass all of cmd.q_cmd"):
        warp_launch(ctl, dict(t, q_cmd=torch.zeros(N, NUM_JOINTS)))
    with pytest.raises(ValueError, match="contiguous"):
        warp_launch(ctl, dict(t, xdot=torch.zeros(6, N).T))
    with pytest.raises(ValueError, match="ctrl_copy needs the PD sum"):
        warp_launch(ctl, t, ctrl_copy=torch.zeros(N, NUM_JOINTS))


def test_layouts_agree(cases):
    """Split, split_rhs and fused layouts: same maths, float32 results equal to rounding."""
    from hybridmimic_rl.control.centroidal_warp import CentroidalWarp

    outs = {}
    for layout in ("split", "split_rhs", "fused"):
        c = CentroidalWarp(N, P, "cpu", layout=layout)
        outs[layout] = launch(c, cases)
    for name in ("F_star", "u_ff", "u_ff_raw", "xddot_cmd"):
        for other in ("split_rhs", "fused"):
            torch.testing.assert_close(outs["split"][name], outs[other][name], rtol=2e-5, atol=2e-4)
    with pytest.raises(ValueError, match="layout must be one of"):
        CentroidalWarp(N, P, "cpu", layout="tiles")
