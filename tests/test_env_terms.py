"""Pure env terms (rewards, observations, terminations, commands, actions, events) on hand-made tensors."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from hybridmimic_rl.control import ControllerNoise
from hybridmimic_rl.envs import actions as A
from hybridmimic_rl.envs import events as E
from hybridmimic_rl.envs import observations as O
from hybridmimic_rl.envs import rewards as R
from hybridmimic_rl.envs import terminations as T
from hybridmimic_rl.envs.commands import AdaptiveSampler, RefState, relative_reference_bodies
from hybridmimic_rl.envs.config import CommandCfg, EventsCfg, MimicEnvCfg, ObservationsCfg
from hybridmimic_rl.envs.terms import obs_dim, obs_slices
from hybridmimic_rl.math import quat as M
from robots.t1 import constants as C

NB, n = len(C.BODY_NAMES), C.NUM_JOINTS


def zquat(angle: float) -> torch.Tensor:
    return torch.tensor([math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)])


def identity_quats(*shape) -> torch.Tensor:
    q = torch.zeros(*shape, 4)
    q[..., 0] = 1.0
    return q


# ---------------------------------------------------------------- math


def test_quaternion_helpers_match_scipy():
    rng = np.random.default_rng(0)
    xyzw = Rotation.random(6, random_state=1).as_quat()
    q = torch.tensor(xyzw[:, [3, 0, 1, 2]], dtype=torch.float64)
    v = torch.tensor(rng.normal(size=(6, 3)))
    R_ = Rotation.from_quat(xyzw)
    np.testing.assert_allclose(M.quat_apply(q, v).numpy(), R_.apply(v.numpy()), atol=1e-12)
    np.testing.assert_allclose(M.quat_to_matrix(q).numpy(), R_.as_matrix(), atol=1e-12)
    prod = (R_ * Rotation.from_quat(np.roll(xyzw, 2, 0))).as_quat()[:, [3, 0, 1, 2]]
    qq = M.quat_mul(q, torch.roll(q, 2, 0)).numpy()
    np.testing.assert_allclose(np.abs((qq * prod).sum(-1)), 1.0, atol=1e-12)  # a * b = scipy's a * b
    np.testing.assert_allclose(np.linalg.norm(qq, axis=-1), 1.0, atol=1e-12)
    m = R_.as_matrix()
    np.testing.assert_allclose(M.rot6d(q).numpy(), np.concatenate([m[:, :, 0], m[:, :, 1]], -1), atol=1e-12)
    b = torch.roll(q, 1, 0)
    ang = (Rotation.from_quat(xyzw) * Rotation.from_quat(np.roll(xyzw, 1, 0)).inv()).magnitude()
    np.testing.assert_allclose(M.quat_error_magnitude(q, b).numpy(), ang, atol=1e-9)
    np.testing.assert_allclose(M.quat_error_magnitude(q, -q).numpy(), 0.0, atol=1e-6)  # double cover
    yaw = R_.as_euler("ZYX")[:, 0]
    np.testing.assert_allclose(
        M.yaw_quat(q).numpy(), np.stack([np.cos(yaw / 2), 0 * yaw, 0 * yaw, np.sin(yaw / 2)], -1), atol=1e-12
    )
    e = rng.uniform(-1, 1, size=(6, 3))
    qe = M.quat_from_euler_xyz(*torch.tensor(e).unbind(-1))
    ref = Rotation.from_euler("ZYX", e[:, ::-1]).as_quat()[:, [3, 0, 1, 2]]
    np.testing.assert_allclose(np.abs((qe.numpy() * ref).sum(-1)), 1.0, atol=1e-12)


# ---------------------------------------------------------------- rewards


def fake_env(N: int = 2) -> SimpleNamespace:
    ref = RefState(
        joint_pos=torch.zeros(N, n),
        joint_vel=torch.zeros(N, n),
        body_pos_w=torch.zeros(N, NB, 3),
        body_quat_w=identity_quats(N, NB),
        body_lin_vel_w=torch.zeros(N, NB, 3),
        body_ang_vel_w=torch.zeros(N, NB, 3),
        contact=torch.ones(N, 2),
    )
    sim = SimpleNamespace(
        body_pos_w=torch.zeros(N, NB, 3),
        body_quat_w=identity_quats(N, NB),
        body_lin_vel_w=torch.zeros(N, NB, 3),
        body_ang_vel_w=torch.zeros(N, NB, 3),
        body_contact_force=torch.zeros(N, NB),
        foot_wrench=torch.zeros(N, 2, 6),
        foot_normal_force=torch.zeros(N, 2),
    )
    cfg = MimicEnvCfg()
    return SimpleNamespace(
        num_envs=N,
        device=torch.device("cpu"),
        cfg=cfg,
        ref=ref,
        sim=sim,
        ref_body_pos_rel=torch.zeros(N, NB, 3),
        ref_body_quat_rel=identity_quats(N, NB),
        tracked_ids=torch.tensor([0, 5, 17]),
        undesired_ids=torch.tensor([0, 6, 15]),
        action=torch.zeros(N, 4),
        prev_action=torch.zeros(N, 4),
        F_star=torch.zeros(N, 2, 6),
        u_ff_raw=torch.zeros(N, n),
        xddot_cmd=torch.zeros(N, 6),
        xddot_sim=torch.zeros(N, 6),
        w=torch.zeros(N, 2),
        tau_limit=torch.tensor(C.TORQUE_LIMIT, dtype=torch.float32),
    )


def test_tracking_rewards_hand_computed():
    env = fake_env()
    env.sim.body_pos_w[0, 0] = torch.tensor([0.3, 0.0, 0.0])  # anchor 0.3 m off: eps = 0.09
    env.sim.body_quat_w[0, 0] = zquat(0.4)  # anchor 0.4 rad off
    assert R.anchor_pos(env, sigma=0.3).tolist() == pytest.approx([math.exp(-1.0), 1.0], rel=1e-5)
    assert R.anchor_ori(env, sigma=0.4).tolist() == pytest.approx([math.exp(-1.0), 1.0], rel=1e-5)
    # body terms average the squared error over the tracked bodies (0, 5, 17); body 1 is untracked
    env.sim.body_pos_w[1, 5] = torch.tensor([0.0, 0.2, 0.0])
    env.sim.body_pos_w[1, 1] = torch.tensor([5.0, 5.0, 5.0])
    assert R.body_pos(env, sigma=0.2)[1].item() == pytest.approx(
        math.exp(-(0.04 / 3) / 0.04), rel=1e-5
    )
    env.sim.body_quat_w[1, 17] = zquat(0.3)
    assert R.body_ori(env, sigma=0.3)[1].item() == pytest.approx(
        math.exp(-(0.09 / 3) / 0.09), rel=1e-4
    )
    env.sim.body_lin_vel_w[1, 0] = torch.tensor([1.0, 0.0, 0.0])
    env.sim.body_ang_vel_w[1, 0] = torch.tensor([0.0, 0.0, 2.0])
    assert R.body_lin_vel(env, sigma=0.5)[1].item() == pytest.approx(
        math.exp(-(1 / 3) / 0.25), rel=1e-5
    )
    assert R.body_ang_vel(env, sigma=2.09)[1].item() == pytest.approx(
        math.exp(-(4 / 3) / 2.09**2), rel=1e-5
    )


def test_regularisation_rewards():
    env = fake_env()
    env.action[0] = torch.tensor([1.0, 2.0, 0.0, 0.0])
    env.prev_action[0] = torch.tensor([0.0, 1.0, 0.0, 3.0])
    assert R.action_rate(env).tolist() == pytest.approx([11.0, 0.0])
    env.sim.body_contact_force[0] = 0.0
    env.sim.body_contact_force[0, 6] = 5.0  # left hand on the ground: undesired
    env.sim.body_contact_force[0, 15] = 0.5  # below the 1 N threshold
    env.sim.body_contact_force[1, 17] = 300.0  # a foot: not in undesired_ids
    assert R.undesired_contacts(env, threshold=1.0).tolist() == [1.0, 0.0]


def test_hybrid_rewards_hand_computed():
    env = fake_env()
    env.F_star[0, 0, 2] = 150.0
    env.sim.foot_wrench[0, 0, 2] = 200.0  # 50 N error: eps = 2500, sigma 100 -> e^-0.25
    env.sim.foot_wrench[1] = env.F_star[1]
    assert R.grf(env, sigma=100.0).tolist() == pytest.approx([math.exp(-0.25), 1.0], rel=1e-5)
    # contact state: left foot loaded (30 N > 20 N) -> w_sim = +5, right foot 10 N -> -5; w = 0
    env.sim.foot_normal_force[:] = torch.tensor([30.0, 10.0])
    s5 = 1.0 / (1.0 + math.exp(-5.0))
    expect = -((s5 - 0.5) ** 2 + (1 - s5 - 0.5) ** 2)
    assert R.contact_state(env).tolist() == pytest.approx([expect, expect], rel=1e-5)
    env.w[1] = torch.tensor([5.0, -5.0])
    assert R.contact_state(env)[1].item() == pytest.approx(0.0, abs=1e-7)
    # torque limit: knee (60 N m) at -0.95 limit, soft limit 0.9 -> penalty 0.05 * 60 = 3
    knee = C.JOINT_NAMES.index("Left_Knee_Pitch")
    env.u_ff_raw[0, knee] = -0.95 * 60.0
    env.u_ff_raw[1, knee] = 0.85 * 60.0
    assert R.torque_limit(env, soft_ratio=0.9).tolist() == pytest.approx([-3.0, 0.0], rel=1e-5)
    env.xddot_cmd[0] = torch.tensor([6.0, 0, 0, 0, 12.0, 0])
    assert R.centroidal_acc_lin(env, sigma=6.0).tolist() == pytest.approx(
        [math.exp(-1), 1.0], rel=1e-5
    )
    assert R.centroidal_acc_ang(env, sigma=12.0).tolist() == pytest.approx(
        [math.exp(-1), 1.0], rel=1e-5
    )


def test_compute_rewards_weights_and_dt():
    env = fake_env()
    rc = env.cfg.rewards
    chosen = {"anchor_pos": rc.anchor_pos, "action_rate": rc.action_rate}
    total, terms = R.compute_rewards(env, chosen, scale=0.02)
    env.action[0, 0] = 1.0
    total2, terms2 = R.compute_rewards(env, chosen, scale=0.02)
    assert total.tolist() == pytest.approx([0.7 * 0.02] * 2)
    assert terms2["action_rate"].tolist() == pytest.approx([-0.08 * 0.02, 0.0])
    assert total2[0].item() == pytest.approx(0.02 * (0.7 - 0.08))


def test_relative_reference_bodies():
    N = 1
    ref_pos = torch.zeros(N, NB, 3)
    ref_pos[0, 0] = torch.tensor([1.0, 1.0, 0.7])
    ref_pos[0, 5] = torch.tensor([2.0, 1.0, 0.5])  # 1 m ahead (+x) of the reference anchor
    ref_quat = identity_quats(N, NB)
    anchor_pos = torch.tensor([[-3.0, 4.0, 0.6]])
    anchor_quat = M.quat_mul(
        zquat(math.pi / 2)[None], M.quat_from_euler_xyz(*torch.tensor([[0.2, 0.1, 0.0]]).T)
    )
    pos, quat = relative_reference_bodies(ref_pos, ref_quat, anchor_pos, anchor_quat)
    # anchor moved onto the robot's x-y, keeping the reference height; body 5 turned by +90 deg yaw
    np.testing.assert_allclose(pos[0, 0].numpy(), [-3.0, 4.0, 0.7], atol=1e-6)
    np.testing.assert_allclose(pos[0, 5].numpy(), [-3.0, 5.0, 0.5], atol=1e-6)
    np.testing.assert_allclose(M.quat_error_magnitude(quat[0, 5], zquat(math.pi / 2)).item(), 0.0, atol=1e-3)


# ---------------------------------------------------------------- terminations


def test_terminations_on_constructed_states():
    z = torch.tensor([[0.0, 0.0, 0.7], [0.0, 0.0, 0.7], [0.0, 0.0, 0.7]])
    robot = torch.tensor([[0.0, 0.0, 0.7], [5.0, 0.0, 0.5], [0.0, 0.0, 0.4]])  # x error alone: no
    assert T.anchor_height(z, robot, 0.25).tolist() == [False, False, True]
    ref_q = identity_quats(3)
    q = torch.stack(
        [
            zquat(3.0),
            M.quat_from_euler_xyz(*torch.tensor([0.5, 0.0, 0.0])),
            M.quat_from_euler_xyz(*torch.tensor([0.0, 1.0, 0.0])),
        ]
    )
    # pure yaw: g unchanged; roll 0.5: 1 - cos 0.5 = 0.12; pitch 1.0: 1 - cos 1 = 0.46 (< 0.8)
    assert T.anchor_orientation(ref_q, q, 0.8).tolist() == [False, False, False]
    q_fall = M.quat_from_euler_xyz(*torch.tensor([[0.0, 1.8, 0.0]]).T)  # 1 - cos 1.8 = 1.23
    assert T.anchor_orientation(ref_q[:1], q_fall, 0.8).tolist() == [True]
    ee_ref = torch.zeros(2, 4, 3)
    ee = ee_ref.clone()
    ee[1, 3, 2] = 0.3  # one hand 0.3 m too high
    ee[0, :, 0] = 1.0  # horizontal offsets do not count
    assert T.ee_height(ee_ref, ee, 0.25).tolist() == [False, True]
    qpos, qvel = torch.zeros(3, 30), torch.zeros(3, 29)
    qvel[1, 4] = float("nan")
    qvel[2, 10] = 2e3
    assert T.physics_failure(qpos, qvel, 1e3).tolist() == [False, True, True]
    steps = torch.tensor([10, 500, 3])
    phase = torch.tensor([0.2, 0.2, 0.995])  # within half a dt of the end
    assert T.time_out(steps, 500, phase, 1.0, 0.02).tolist() == [False, True, True]


# ---------------------------------------------------------------- commands


def test_adaptive_sampler_weights_failures():
    gen = torch.Generator().manual_seed(0)
    cfg = CommandCfg(adaptive_alpha=0.5, adaptive_kernel_size=2, adaptive_lambda=0.8)
    s = AdaptiveSampler(5.0, cfg, torch.device("cpu"), gen)
    assert s.num_bins == 5
    np.testing.assert_allclose(s.probabilities().numpy(), 0.2, atol=1e-6)
    s.update(torch.tensor([3.5, 3.2, 3.9]))  # three failures in bin 3
    p = s.probabilities()
    u = 0.1 / 5
    raw = np.array([u, u, u, 1.5 + u, u])  # EMA: 0.5 * 3 failures
    k = np.array([1.0, 0.8]) / 1.8
    sm = np.array([raw[i] * k[0] + raw[min(i + 1, 4)] * k[1] for i in range(5)])  # looks forward
    np.testing.assert_allclose(p.numpy(), sm / sm.sum(), rtol=1e-5)
    assert p[2] > p[0] and p[3] == p.max()
    t = s.sample(4000)
    assert float(t.min()) >= 0.0 and float(t.max()) <= 5.0
    frac = torch.bincount(s.bin_of(t), minlength=5).float() / 4000
    np.testing.assert_allclose(frac.numpy(), p.numpy(), atol=0.03)
    assert 0.0 < float(s.entropy()) < 1.0


# ---------------------------------------------------------------- observations


def test_policy_frame_and_history():
    oc = ObservationsCfg()
    qpos = torch.zeros(1, 30)
    qpos[0, 3:7] = zquat(math.pi / 2)
    qpos[0, 7:] = torch.tensor(C.DEFAULT_JOINT_POS) + 0.1
    qvel = torch.zeros(1, 29)
    qvel[0, :3] = torch.tensor([1.0, 0.0, 0.0])  # world +x = base -y after a +90 deg yaw
    qvel[0, 3:6] = torch.tensor([0.0, 0.0, 0.5])
    q0 = torch.tensor(C.DEFAULT_JOINT_POS, dtype=torch.float32)
    ref_anchor = dict(body_pos_w=torch.tensor([[[1.0, 2.0, 3.0]]]), body_quat_w=identity_quats(1)[:, None])
    ref = SimpleNamespace(joint_pos=q0[None] + 0.2, joint_vel=torch.ones(1, n), **ref_anchor)
    anchor = dict(body_pos_w=torch.zeros(1, 1, 3), body_quat_w=qpos[:, None, 3:7])
    sim = SimpleNamespace(qpos=qpos, qvel=qvel, **anchor)
    env = SimpleNamespace(ref=ref, sim=sim, default_joint_pos=q0, env_origin=torch.tensor([[1.0, 0.0, 0.0]]))
    f = O.frame(env, oc.policy)
    sl = obs_slices(oc.policy)
    assert f.shape == (1, obs_dim(oc.policy)) == (1, 4 * n + 6)
    np.testing.assert_allclose(f[0, sl["base_lin_vel_b"]].numpy(), [0.0, -1.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(f[0, sl["base_ang_vel_b"]].numpy(), [0.0, 0.0, 0.5], atol=1e-6)
    np.testing.assert_allclose(f[0, sl["q"]].numpy(), 0.1, atol=1e-6)
    np.testing.assert_allclose(f[0, sl["q_ref"]].numpy(), 0.2, atol=1e-6)
    h = O.History(2, 3, 2, torch.device("cpu"))
    h.fill_masked(torch.tensor([True, True]), torch.tensor([[1.0, 1.0], [2.0, 2.0]]))
    h.push(torch.tensor([[3.0, 3.0], [4.0, 4.0]]))
    assert h.flat().tolist() == [[1, 1, 1, 1, 3, 3], [2, 2, 2, 2, 4, 4]]  # oldest first
    h.fill_masked(torch.tensor([False, True]), torch.tensor([[9.0, 9.0], [5.0, 5.0]]))
    assert h.flat().tolist() == [[1, 1, 1, 1, 3, 3], [5, 5, 5, 5, 5, 5]]  # only masked envs refilled
    half = O.noise_half_width(oc.policy, torch.device("cpu"))
    x = torch.zeros(500, obs_dim(oc.policy))
    y = O.add_uniform_noise(x, half, torch.Generator().manual_seed(0))
    assert bool((y.abs() <= half).all()) and float(y[:, : 2 * n].abs().max()) == 0.0
    assert float(y[:, sl["base_lin_vel_b"]].abs().max()) > 0.4  # reaches near the +-0.5 bound
    crit = O.frame(env, oc.critic)
    assert crit.shape == (1, obs_dim(oc.critic)) and crit[0, :6].tolist() == [0.0, 2.0, 3.0, -1.0, 0.0, 0.0]
    np.testing.assert_allclose(crit[0, 12:].numpy(), [0, 1, 0, -1, 0, 0], atol=1e-6)  # R cols of +90 yaw


# ---------------------------------------------------------------- actions / events


@pytest.mark.parametrize(
    "variant,dim", [("beyondmimic", 23), ("hybrid", 54), ("hybrid_fcs", 52), ("hybrid_fcs_rtc", 29)]
)
def test_action_layout_and_processing(variant, dim):
    assert A.action_dim(variant) == dim
    cfg = MimicEnvCfg(variant=variant)
    s = A.ActionScales.from_cfg(cfg, torch.device("cpu"))
    a = torch.ones(2, dim)
    contact = torch.tensor([[1.0, 0.0], [0.0, 1.0]])
    q_ref = torch.linspace(-0.5, 0.5, n).expand(2, n)  # the base of q_cmd (joint_pos_base default)
    out = A.process_actions(a, variant, s, torch.stack([zquat(math.pi / 2)] * 2), contact, (1.0, 0.0), q_ref)
    np.testing.assert_allclose(
        out["q_cmd"][0].numpy(), q_ref[0].numpy() + C.ACTION_SCALE_BEYONDMIMIC, rtol=1e-6, atol=1e-7
    )
    if variant == "beyondmimic":
        assert set(out) == {"q_cmd"}
        return
    if variant == "hybrid_fcs_rtc":  # no reference-torque cost, so no u_ref action
        assert "u_ref" not in out and A.action_slices(variant)["xdot_cmd"] == slice(23, 29)
    else:
        np.testing.assert_allclose(out["u_ref"][0].numpy(), 0.2 * C.TORQUE_LIMIT, rtol=1e-6)
    expect_w = [[1.0, 1.0]] * 2 if variant == "hybrid" else [[1.0, 0.0], [0.0, 1.0]]
    assert out["w"].tolist() == expect_w
    # (0.5, 0.5, 0.5) in the heading frame of a base yawed +90 deg -> world (-0.5, 0.5, 0.5)
    np.testing.assert_allclose(out["xdot_cmd"][0].numpy(), [-0.5, 0.5, 0.5, -0.5, 0.5, 0.5], atol=1e-6)


def test_check_actions_errors():
    with pytest.raises(ValueError, match=r"shape \(2, 23\)"):
        A.check_actions(torch.zeros(2, 22), 2, 23)
    bad = torch.zeros(2, 23)
    bad[1, 3] = float("nan")
    with pytest.raises(ValueError, match=r"NaN/inf in env\(s\) \[1\]"):
        A.check_actions(bad, 2, 23)
    with pytest.raises(TypeError):
        A.check_actions(np.zeros((2, 23)), 2, 23)


def test_reset_state_noise_and_limits():
    N = 400
    ref = RefState(
        joint_pos=torch.tensor(C.DEFAULT_JOINT_POS, dtype=torch.float32).expand(N, -1).clone(),
        joint_vel=torch.zeros(N, n),
        body_pos_w=torch.zeros(N, NB, 3),
        body_quat_w=identity_quats(N, NB),
        body_lin_vel_w=torch.zeros(N, NB, 3),
        body_ang_vel_w=torch.zeros(N, NB, 3),
        contact=torch.ones(N, 2),
    )
    ref.body_pos_w[:, 0, 2] = 0.665
    ref.body_ang_vel_w[:, 0] = torch.tensor([0.0, 0.0, 1.0])
    jr = torch.tensor([[-3.0, 3.0]] * n)
    jr[0] = torch.tensor([-0.05, 0.05])  # a tight joint gets clamped
    qpos, qvel = E.reset_state(ref, EventsCfg(enabled=False), jr, None)
    assert qpos[0, :7].tolist() == pytest.approx([0, 0, 0.665, 1, 0, 0, 0]) and qvel[0, 5] == pytest.approx(
        1.0
    )
    qpos, qvel = E.reset_state(ref, EventsCfg(), jr, torch.Generator().manual_seed(0))
    dq = qpos[:, 8:] - ref.joint_pos[:, 1:]
    assert float(dq.abs().max()) <= 0.1 + 1e-6 and float(dq.abs().max()) > 0.09
    assert float(qpos[:, 7].abs().max()) <= 0.05 + 1e-7
    assert float((qpos[:, 2] - 0.665).abs().max()) <= 0.01 + 1e-6
    np.testing.assert_allclose(torch.linalg.norm(qpos[:, 3:7], dim=-1).numpy(), 1.0, atol=1e-6)
    pushed = E.push_qvel(torch.zeros(N, 29), EventsCfg(), torch.Generator().manual_seed(1))
    assert float(pushed[:, 0].abs().max()) <= 0.5 and float(pushed[:, 5].abs().max()) > 0.7
    assert float(pushed[:, 6:].abs().max()) == 0.0
    iv = E.sample_push_interval(EventsCfg(), N, "cpu", None)
    assert 1.0 <= float(iv.min()) and float(iv.max()) <= 3.0


def test_controller_noise_ranges():
    noise = ControllerNoise.identity(300, "cpu")
    E.sample_controller_noise(noise, EventsCfg(), torch.Generator().manual_seed(0))
    for t in (noise.mass_scale, noise.inertia_scale, noise.jac_scale):
        assert 0.98 <= float(t.min()) and float(t.max()) <= 1.02 and float(t.std()) > 0.005
    assert float(noise.r_offset.abs().max()) <= 0.02


def test_motion_tensors_sample_matches_numpy_interpolation():
    """Reference at arbitrary times against a float64 numpy re-derivation: linear interpolation of
    every field between the neighbouring frames, normalised lerp along the shorter arc for the
    quaternions, the nearer frame's contact labels; times outside the clip are clamped."""
    from hybridmimic_rl.envs.commands import MotionTensors
    from hybridmimic_rl.motion.library import load_motion

    clip = load_motion("walk")
    mt = MotionTensors(clip, torch.device("cpu"))
    T_ = clip.joint_pos.shape[0]
    rng = np.random.default_rng(0)
    edges = [0.0, mt.duration, -1.0, mt.duration + 2.0, 3.0 / clip.fps, 3.4 / clip.fps, 3.6 / clip.fps]
    t = np.concatenate([rng.uniform(0.0, mt.duration, 40), edges])
    ref = mt.sample(torch.tensor(t, dtype=torch.float32))
    f = np.clip(t, 0.0, mt.duration) * clip.fps
    i0 = np.minimum(np.floor(f).astype(int), T_ - 2)
    a = np.clip(f - i0, 0.0, 1.0)

    def lerp(x):
        x = np.asarray(x, dtype=np.float64)
        w = a.reshape(-1, *([1] * (x.ndim - 1)))
        return x[i0] * (1 - w) + x[i0 + 1] * w

    for name in ("joint_pos", "joint_vel", "body_pos_w", "body_lin_vel_w", "body_ang_vel_w"):
        want = lerp(getattr(clip, name))
        np.testing.assert_allclose(getattr(ref, name).numpy(), want, atol=2e-4, err_msg=name)
    q0, q1 = clip.body_quat_w[i0].astype(np.float64), clip.body_quat_w[i0 + 1].astype(np.float64)
    q1 = np.where((q0 * q1).sum(-1, keepdims=True) < 0, -q1, q1)
    q = q0 * (1 - a[:, None, None]) + q1 * a[:, None, None]
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    np.testing.assert_allclose(ref.body_quat_w.numpy(), q, atol=2e-5)  # float32 times: a is good to ~3e-5
    nearer = np.where(a[:, None] < 0.5, clip.contact[i0], clip.contact[i0 + 1])
    np.testing.assert_array_equal(ref.contact.numpy(), nearer)


def test_projected_gravity_against_scipy():
    """World (0, 0, -1) in the body frame: R^T (0, 0, -1) with SciPy's rotation (scalar-last)."""
    rng = np.random.default_rng(3)
    q = rng.normal(size=(64, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    ref = Rotation.from_quat(q[:, [1, 2, 3, 0]]).inv().apply([0.0, 0.0, -1.0])
    got = M.projected_gravity(torch.from_numpy(q)).numpy()
    np.testing.assert_allclose(got, ref, atol=1e-12)
    roll90 = torch.tensor([math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0], dtype=torch.float64)
    np.testing.assert_allclose(M.projected_gravity(roll90).numpy(), [0.0, -1.0, 0.0], atol=1e-12)
