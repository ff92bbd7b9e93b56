"""mujoco_warp backend (Warp cpu) against the MuJoCo-C backend on identical states."""

import numpy as np
import pytest
import torch

from hybridmimic_rl.sim import SimOverflowError, make_backend
from robots.t1 import constants as C

N = 3
WEIGHT = C.TOTAL_MASS * C.GRAVITY


def states(rng):
    """World 0: home pose at rest on the floor; worlds 1, 2: non-trivial pose and velocity in the air."""
    q = np.tile(C.DEFAULT_QPOS, (N, 1))
    v = np.zeros((N, 29))
    q[1:, 7:] += rng.uniform(-0.3, 0.3, (N - 1, 23))
    quat = np.array([0.95, 0.12, -0.1, 0.25])
    q[1:, 3:7] = quat / np.linalg.norm(quat)
    q[1:, 2] = 1.6
    v[1:] = rng.normal(0.0, 0.7, (N - 1, 29))
    return q, v


def pd_hook(backend):
    kp = torch.tensor(C.KP_BEYONDMIMIC, dtype=torch.float32, device=backend.device)
    kd = torch.tensor(C.KD_BEYONDMIMIC, dtype=torch.float32, device=backend.device)
    q0 = torch.tensor(C.DEFAULT_JOINT_POS, dtype=torch.float32, device=backend.device)
    backend.ctrl[:] = kp * (q0 - backend.qpos[:, 7:]) - kd * backend.qvel[:, 6:]


@pytest.fixture(scope="module")
def pair():
    w = make_backend("warp", N, device="cpu")
    c = make_backend("mjc", N)
    return w, c


def reset_both(pair, q, v):
    for b in pair:
        b.set_substep_hook(None)
        b.reset(torch.arange(N), torch.tensor(q), torch.tensor(v))


def rel_err(a, b):
    a, b = a.double(), b.double()
    return ((a - b).norm() / b.norm().clamp_min(1e-9)).item()


def test_controller_inputs_parity(pair):
    q, v = states(np.random.default_rng(0))
    reset_both(pair, q, v)
    w, c = pair
    for i in range(N):
        assert rel_err(w.qfrc_bias[i], c.qfrc_bias[i]) < 1e-4
        for k in range(2):
            assert rel_err(w.foot_jac[i, k], c.foot_jac[i, k]) < 1e-4
        assert rel_err(w.inertia_com[i], c.inertia_com[i]) < 1e-4
        assert rel_err(w.com_vel[i], c.com_vel[i]) < 1e-4
    for name in ("foot_pos", "com_pos", "body_pos_w", "body_quat_w"):
        torch.testing.assert_close(getattr(w, name), getattr(c, name), atol=1e-5, rtol=1e-5, msg=name)
    for name in ("base_ang_vel_w", "body_ang_vel_w", "body_lin_vel_w"):
        torch.testing.assert_close(getattr(w, name), getattr(c, name), atol=1e-4, rtol=1e-4, msg=name)
    torch.testing.assert_close(w.total_mass, c.total_mass)


def test_contact_wrench_parity_and_standing(pair):
    """Settle with PD on MuJoCo C, copy the state to both, one step: per-foot wrenches agree."""
    w, c = pair
    q, v = np.tile(C.DEFAULT_QPOS, (N, 1)), np.zeros((N, 29))
    c.reset(torch.arange(N), torch.tensor(q), torch.tensor(v))
    c.set_substep_hook(pd_hook)
    c.step(300)
    qs = np.array([d.qpos for d in c.datas])
    vs = np.array([d.qvel for d in c.datas])
    reset_both(pair, qs, vs)
    for b in pair:
        b.set_substep_hook(pd_hook)
        b.step(1)
    assert (w.foot_wrench - c.foot_wrench).abs().max().item() < 0.01 * WEIGHT
    assert (w.body_contact_force - c.body_contact_force).abs().max().item() < 0.01 * WEIGHT
    # standing robot on warp: the feet carry the weight
    w.step(100)
    assert w.foot_normal_force.sum(-1).numpy() == pytest.approx(np.full(N, WEIGHT), rel=0.02)
    assert len(w.check()) == 0


def test_zero_torque_rollout_in_the_air(pair):
    """100 steps from a pose 1.6 m above the floor: no contacts during the 0.2 s fall, so the
    trajectory is a smooth ODE (plus joint friction-loss rows) and both solvers must agree."""
    q, v = states(np.random.default_rng(3))
    q, v = q[1:].repeat(2, 0)[:N], v[1:].repeat(2, 0)[:N]
    reset_both(pair, q, v)
    w, c = pair
    w.step(100)
    c.step(100)
    assert c.body_contact_force.abs().max().item() == 0.0
    assert (w.qpos - c.qpos).abs().max().item() < 1e-3


def test_hook_order_and_torque(pair):
    w, c = pair
    q, v = states(np.random.default_rng(4))
    reset_both(pair, q, v)
    seen = []

    def hook(b):
        seen.append(b.time.clone())
        b.ctrl.fill_(3.0)

    w.set_substep_hook(hook)
    c.set_substep_hook(lambda b: b.ctrl.fill_(3.0))
    w.step(4)
    c.step(4)
    assert len(seen) == 4
    np.testing.assert_allclose(torch.stack(seen)[:, 0].numpy(), np.arange(4) * C.PHYSICS_DT, atol=1e-6)
    assert (w.qpos - c.qpos).abs().max().item() < 1e-4
    assert rel_err(w.qfrc_bias[1], c.qfrc_bias[1]) < 1e-4


def test_domain_randomisation_parity(pair):
    w, c = pair
    rng = np.random.default_rng(5)
    mass = (w.default_body_mass.numpy() * rng.uniform(0.8, 1.2, (N, 24))).astype(np.float64)
    ipos = w.default_body_com.numpy() + rng.uniform(-0.02, 0.02, (N, 24, 3))
    q, v = states(rng)
    for b in pair:
        b.set_body_mass(torch.arange(N), mass)
        b.set_body_com(torch.arange(N), ipos)
        b.set_foot_friction(torch.arange(N), np.array([0.3, 0.6, 1.2]))
    reset_both(pair, q, v)
    torch.testing.assert_close(w.total_mass, torch.tensor(mass.sum(1), dtype=torch.float32))
    for i in range(N):
        assert rel_err(w.qfrc_bias[i], c.qfrc_bias[i]) < 1e-4
        assert rel_err(w.inertia_com[i], c.inertia_com[i]) < 1e-4
    torch.testing.assert_close(w.com_pos, c.com_pos, atol=1e-5, rtol=1e-5)
    # restore defaults for the other tests of this module
    for b in pair:
        b.set_body_mass(torch.arange(N), b.default_body_mass[None].repeat(N, 1))
        b.set_body_com(torch.arange(N), b.default_body_com[None].repeat(N, 1, 1))
        b.set_foot_friction(torch.arange(N), np.ones(N))


def test_overflow_and_bad_inputs():
    b = make_backend("warp", 1, device="cpu", njmax=16)
    q = C.DEFAULT_QPOS.copy()
    q[2] = 0.4  # knees in the floor: more than 16 constraint rows
    b.reset([0], q[None], np.zeros((1, 29)))
    b.step(1)
    with pytest.raises(SimOverflowError, match="njmax"):
        b.check()
    with pytest.raises(ValueError, match="device"):
        make_backend("warp", 1, device="tpu")
    with pytest.raises(ValueError, match="nconmax"):
        make_backend("warp", 1, nconmax=0)
    with pytest.raises(TypeError, match="unknown option"):
        make_backend("warp", 1, foo=1)


def test_masked_reset_matches_mujoco_warp_reset_data():
    """Our masked reset kernel (+ step1) against mujoco_warp's own reset_data on a stepped state:
    the reset worlds evolve identically afterwards, the other worlds are untouched."""
    import mujoco_warp as mjw
    import warp as wp

    q, v = states(np.random.default_rng(3))
    ours, ref = make_backend("warp", N, device="cpu"), make_backend("warp", N, device="cpu")
    for b in (ours, ref):
        b.reset(torch.arange(N), torch.tensor(q), torch.tensor(v))
        b.set_substep_hook(pd_hook)
        b.step(20)  # non-zero time, warm start, ctrl, contacts
    mask = torch.tensor([True, False, True])
    q1, v1 = torch.tensor(np.tile(C.DEFAULT_QPOS, (N, 1)), dtype=torch.float32), torch.zeros(N, 29)
    keep_q, keep_t = ours.qpos[1].clone(), ours.time[1].clone()
    ours.reset_masked(mask, q1, v1)
    with ref._ordered():  # the reference: mujoco_warp's reset_data, then the rows, then step1
        m = wp.zeros(N, dtype=bool)
        wp.to_torch(m).copy_(mask)
        mjw.reset_data(ref.m, ref.d, reset=m)
        ref.qpos[mask], ref.qvel[mask] = q1[mask], v1[mask]
        ref.foot_wrench[mask], ref.body_contact_force[mask] = 0.0, 0.0
        ref._step1()
    torch.testing.assert_close(ours.qpos[1], keep_q, rtol=0, atol=0)
    torch.testing.assert_close(ours.time[1], keep_t, rtol=0, atol=0)
    assert torch.all(ours.time[mask] == 0) and torch.all(ours.ctrl[mask] == 0)
    for name in ("qpos", "qvel", "foot_jac", "qfrc_bias", "com_pos", "foot_wrench"):
        torch.testing.assert_close(getattr(ours, name)[mask], getattr(ref, name)[mask], msg=name)
    for b in (ours, ref):
        b.step(10)
    for name in ("qpos", "qvel", "foot_wrench"):
        torch.testing.assert_close(getattr(ours, name)[mask], getattr(ref, name)[mask], atol=1e-5, rtol=1e-5,
                                   msg=name)  # fmt: skip
