"""MuJoCo-C backend: controller inputs against independent references, contacts, hook, errors."""

import mujoco
import numpy as np
import pytest
import torch

from hybridmimic_rl.sim import SimOverflowError, make_backend
from robots.t1 import constants as C


def moving_state(rng, n):
    q = np.tile(C.DEFAULT_QPOS, (n, 1))
    q[:, 7:] += rng.uniform(-0.3, 0.3, (n, 23))
    quat = np.array([0.96, 0.1, -0.15, 0.2])
    q[:, 3:7] = quat / np.linalg.norm(quat)
    q[:, 2] = 1.5
    v = rng.normal(0.0, 0.8, (n, 29))
    return q, v


@pytest.fixture(scope="module")
def sim():
    b = make_backend("mjc", 2)
    q, v = moving_state(np.random.default_rng(1), 2)
    b.reset(torch.arange(2), torch.tensor(q), torch.tensor(v))
    return b


def test_jacobian_matches_finite_differences(sim):
    m, d0 = sim.models[0], sim.datas[0]
    d = mujoco.MjData(m)
    q0 = d0.qpos.copy()
    eps = 1e-6
    for k, sid in enumerate(sim.idx.foot_sites):
        J = sim.foot_jac[0, k].double().numpy()
        for j in range(m.nv):
            dq = np.zeros(m.nv)
            dq[j] = eps
            pos, quats = [], []
            for s in (1, -1):
                d.qpos[:] = q0
                mujoco.mj_integratePos(m, d.qpos, s * dq, 1.0)
                mujoco.mj_kinematics(m, d)
                pos.append(d.site_xpos[sid].copy())
                quats.append(d.site_xmat[sid].reshape(3, 3).copy())
            np.testing.assert_allclose((pos[0] - pos[1]) / (2 * eps), J[:3, j], atol=1e-4)
            dR = (quats[0] - quats[1]) / (2 * eps) @ quats[0].T  # skew(omega)
            omega = np.array([dR[2, 1], dR[0, 2], dR[1, 0]])
            np.testing.assert_allclose(omega, J[3:, j], atol=1e-4)


def test_inertia_com_reproduces_angular_momentum(sim):
    """Rigid rotation (joints still): L about the CoM = I_c omega (MuJoCo's subtree_angmom)."""
    m = sim.models[0]
    d = mujoco.MjData(m)
    d.qpos[:] = sim.datas[0].qpos
    omega_body = np.array([0.3, -1.2, 0.7])
    d.qvel[3:6] = omega_body
    mujoco.mj_forward(m, d)
    mujoco.mj_subtreeVel(m, d)
    b = make_backend("mjc", 1)
    b.reset([0], d.qpos[None], d.qvel[None])
    Ic = b.inertia_com[0].double().numpy()
    omega_w = d.xmat[1].reshape(3, 3) @ omega_body
    np.testing.assert_allclose(b.base_ang_vel_w[0].double().numpy(), omega_w, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(Ic @ omega_w, d.subtree_angmom[1], rtol=1e-4, atol=1e-5)
    assert np.allclose(Ic, Ic.T, atol=1e-6) and np.all(np.linalg.eigvalsh(Ic) > 0)


def test_com_and_body_velocities(sim):
    m, d = sim.models[1], sim.datas[1]
    assert sim.total_mass[1].item() == pytest.approx(C.TOTAL_MASS, rel=1e-4)
    com = (m.body_mass[1:, None] * d.xipos[1:]).sum(0) / m.body_mass[1:].sum()
    np.testing.assert_allclose(sim.com_pos[1].double().numpy(), com, atol=1e-5)
    v6 = np.zeros(6)
    for b in (1, 7, 17, 24):
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_XBODY, b, v6, 0)  # at the body frame origin
        ang = sim.body_ang_vel_w[1, b - 1].double().numpy()
        lin = sim.body_lin_vel_w[1, b - 1].double().numpy()
        np.testing.assert_allclose(ang, v6[:3], rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(lin, v6[3:], rtol=1e-5, atol=1e-5)
    # CoM velocity = d(com)/dt along qvel (finite difference of the state)
    d2 = mujoco.MjData(m)
    eps = 1e-6
    coms = []
    for s in (1, -1):
        d2.qpos[:] = d.qpos
        mujoco.mj_integratePos(m, d2.qpos, d.qvel, s * eps)
        mujoco.mj_kinematics(m, d2)
        mujoco.mj_comPos(m, d2)
        coms.append(d2.subtree_com[1].copy())
    np.testing.assert_allclose(sim.com_vel[1].double().numpy(), (coms[0] - coms[1]) / (2 * eps), atol=1e-4)


def pd_hook(backend):
    kp = torch.tensor(C.KP_BEYONDMIMIC, dtype=torch.float32)
    kd = torch.tensor(C.KD_BEYONDMIMIC, dtype=torch.float32)
    q0 = torch.tensor(C.DEFAULT_JOINT_POS, dtype=torch.float32)
    backend.ctrl[:] = kp * (q0 - backend.qpos[:, 7:]) - kd * backend.qvel[:, 6:]


def test_standing_normal_forces_equal_weight():
    b = make_backend("mjc", 1)
    b.reset([0], C.DEFAULT_QPOS[None], np.zeros((1, 29)))
    b.set_substep_hook(pd_hook)
    for _ in range(50):
        b.step(10)
    weight = C.TOTAL_MASS * C.GRAVITY
    assert b.foot_normal_force.sum().item() == pytest.approx(weight, rel=0.02)
    assert b.foot_normal_force.min().item() > 0.3 * weight  # both feet carry load
    np.testing.assert_allclose(b.foot_wrench[0, :, 2].numpy(), b.foot_normal_force[0].numpy())
    feet = [C.BODY_NAMES.index(f) for f in C.FOOT_BODIES]
    fn = b.foot_normal_force[0].numpy()
    np.testing.assert_allclose(b.body_contact_force[0, feet].numpy(), fn, rtol=1e-3)
    assert b.body_contact_force[0].sum().item() == pytest.approx(b.foot_normal_force.sum().item(), rel=1e-3)
    assert len(b.check()) == 0


def test_hook_called_between_step1_and_step2_and_applied():
    b = make_backend("mjc", 2)
    q, v = moving_state(np.random.default_rng(2), 2)
    b.reset(torch.arange(2), torch.tensor(q), torch.tensor(v))
    calls = []

    def hook(be):
        d = be.datas[0]
        # controller inputs describe the current (pre-step2) state: qfrc_bias from MuJoCo's step1
        np.testing.assert_allclose(be.qpos[0].double().numpy(), d.qpos, atol=1e-6)
        calls.append(d.time)
        be.ctrl[:] = 5.0

    b.set_substep_hook(hook)
    b.step(3)
    assert len(calls) == 3 and calls == sorted(calls) and len(set(calls)) == 3
    # the hook's torque was applied: reference rollout with MuJoCo C and ctrl = 5
    m = b.models[0]
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = q[0], v[0]
    d.ctrl[:] = 5.0
    for _ in range(3):
        mujoco.mj_step(m, d)
    np.testing.assert_allclose(b.qpos[0].double().numpy(), d.qpos, atol=1e-6)
    mujoco.mj_forward(m, d)  # after step the views describe the *new* state
    np.testing.assert_allclose(b.qfrc_bias[0].double().numpy(), d.qfrc_bias, rtol=1e-5, atol=1e-4)


def test_domain_randomisation_changes_model():
    b = make_backend("mjc", 2)
    mass = b.default_body_mass.clone()[None].repeat(1, 1)
    mass[0, 0] += 2.0
    b.set_body_mass([1], mass)
    b.reset([0, 1], np.tile(C.DEFAULT_QPOS, (2, 1)), np.zeros((2, 29)))
    assert b.total_mass[1].item() == pytest.approx(C.TOTAL_MASS + 2.0, rel=1e-4)
    assert b.total_mass[0].item() == pytest.approx(C.TOTAL_MASS, rel=1e-4)
    assert b.models[1].body_subtreemass[0] == pytest.approx(C.TOTAL_MASS + 2.0, rel=1e-4)
    ipos = b.default_body_com.clone()[None]
    ipos[0, 0, 0] += 0.05
    b.set_body_com([0], ipos)
    b.set_foot_friction([0, 1], [0.4, 0.9])
    assert b.models[0].geom_friction[b.idx.foot_geoms[0][0], 0] == pytest.approx(0.4)
    ref = make_backend("mjc", 1)  # default model, same (home) state
    b.reset([0], C.DEFAULT_QPOS[None], np.zeros((1, 29)))
    shift = b.default_body_mass[0].item() * 0.05 / C.TOTAL_MASS  # trunk axes = world at home
    assert (b.com_pos[0, 0] - ref.com_pos[0, 0]).item() == pytest.approx(shift, rel=1e-3)
    with pytest.raises(ValueError, match="mass"):
        b.set_body_mass([0], np.ones((1, 3)))


def test_bad_inputs(tmp_path):
    with pytest.raises(ValueError, match="unknown backend"):
        make_backend("bullet", 1)
    for n in (0, -3, 1.5):
        with pytest.raises(ValueError, match="nworld"):
            make_backend("mjc", n)
    with pytest.raises(ValueError, match="device"):
        make_backend("mjc", 1, device="tpu")
    missing = tmp_path / "nope.xml"
    with pytest.raises(FileNotFoundError, match=str(missing)):
        make_backend("mjc", 1, model_path=missing)
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body></mujoco>")
    with pytest.raises(ValueError, match=str(bad)):
        make_backend("mjc", 1, model_path=bad)
    with pytest.raises(TypeError, match="unknown option"):
        make_backend("mjc", 1, njmax=10)
    b = make_backend("mjc", 1)
    with pytest.raises(ValueError, match="qpos"):
        b.reset([0], np.zeros((1, 29)), np.zeros((1, 29)))
    with pytest.raises(IndexError):
        b.reset([3], np.zeros((1, 30)), np.zeros((1, 29)))
    with pytest.raises(ValueError, match="nsubsteps"):
        b.step(0)


def test_overflow_raises(tmp_path):
    small = tmp_path / "t1_small_arena.xml"
    small.write_text(C.T1_XML.read_text().replace('<size memory="2M"/>', '<size memory="40K"/>'))
    b = make_backend("mjc", 1, model_path=small)
    q = C.DEFAULT_QPOS.copy()
    q[2] = 0.2  # deep in the floor: many contacts
    b.reset([0], q[None], np.zeros((1, 29)))
    with pytest.raises(SimOverflowError):
        b.step(1)
