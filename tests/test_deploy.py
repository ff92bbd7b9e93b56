"""Single-robot deploy loop (MuJoCo C + ONNX + numpy controller) from the exported files only."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from support import make_sway_clip, train_tiny

from hybridmimic_rl.eval.deploy import DeployCfg, decode_action, observation_frame, run_deploy
from hybridmimic_rl.motion import load_clip
from hybridmimic_rl.rl.export import export_checkpoint, load_metadata


@pytest.fixture(scope="module")
def bundle(tmp_path_factory):
    d = tmp_path_factory.mktemp("deploy")
    clip_path = make_sway_clip(d / "sway.npz")
    r = train_tiny(d, clip_path)
    onnx_path, meta_path = export_checkpoint(d / "run" / "model_2.pt", d / "exported")
    return r, onnx_path, meta_path, load_clip(clip_path)


@pytest.mark.parametrize("hz", [500.0, 350.0])
def test_deploy_runs_with_finite_state(bundle, hz):
    _, onnx_path, meta_path, clip = bundle
    res = run_deploy(onnx_path, meta_path, clip, DeployCfg(controller_hz=hz, steps=30))
    assert res.physics_steps == 300  # 30 policy steps x decimation 10
    assert res.base.pos.shape == (30, 3) and res.ref_base.pos.shape == (30, 3)
    for arr in (res.base.pos, res.base.quat, res.logs["u_ff"], res.logs["u"], res.logs["F_star"]):
        assert np.all(np.isfinite(arr))
    # The controller ran at the asked rate: 0.6 s at 500 Hz = every physics step, at 350 Hz = 210 ticks.
    assert res.controller_ticks == (300 if hz == 500.0 else 210)
    # The feedforward is a real holding torque: F* carries the robot's weight (sum F_z ~ m g).
    fz = res.logs["F_star"][:, :, 2].sum(-1)
    assert np.all(np.abs(res.logs["u_ff"]).max(-1) > 0)
    assert np.median(fz) == pytest.approx(31.614 * 9.81, rel=0.5)
    tau = np.array(load_metadata(meta_path)["torque_limit"])
    assert np.all(np.abs(res.logs["u"]) <= tau + 1e-9)


def test_deploy_obs_and_action_match_the_env(bundle):
    """The deploy loop's observation frame and action decoding equal MimicEnv's for the same state."""
    r, _, meta_path, _ = bundle
    meta = load_metadata(meta_path)
    env = r.env
    s = env.sim
    ref = {
        "joint_pos": env.ref.joint_pos[0].double().numpy(),
        "joint_vel": env.ref.joint_vel[0].double().numpy(),
    }
    frame = observation_frame(meta, ref, s.qpos[0].double().numpy(), s.qvel[0].double().numpy())
    from hybridmimic_rl.envs import observations as O

    env_frame = O.frame(env, env.cfg.observations.policy)[0]
    np.testing.assert_allclose(frame, env_frame.double().numpy(), atol=1e-5)

    from hybridmimic_rl.envs.actions import process_actions

    a = torch.randn(1, env.num_actions, generator=torch.Generator().manual_seed(0))
    quat = torch.tensor([[0.9238795, 0.0, 0.0, 0.3826834]])  # 45 deg heading
    contact = torch.tensor([[1.0, 0.0]])
    q_ref = env.ref.joint_pos[:1]  # the observation's reference joints: the base of q_cmd
    want = process_actions(a, "hybrid", env.scales, quat, contact, (1.0, 0.0), q_ref)
    got = decode_action(meta, a[0].double().numpy(), quat[0].double().numpy(), contact[0].double().numpy(),
                        ref["joint_pos"])  # fmt: skip
    for k in ("q_cmd", "u_ref", "w", "xdot_cmd"):
        np.testing.assert_allclose(got[k], want[k][0].double().numpy(), atol=1e-5, err_msg=k)


def test_deploy_rejects_bad_rate(bundle):
    _, onnx_path, meta_path, clip = bundle
    with pytest.raises(ValueError, match="controller_hz"):
        run_deploy(onnx_path, meta_path, clip, DeployCfg(controller_hz=0.0, steps=1))


@pytest.mark.parametrize("hz", [500.0, 350.0])
def test_kinematic_model_rollout_matches_mujoco_on_the_nominal_robot(bundle, hz):
    """``model="kinematic"``: the controller's J, H, r, m, I_c, xdot come from KinematicRobotModel
    (pytorch-kinematics + MJCF inertials, float64) fed with qpos/qvel only — what a robot measures.
    On the nominal robot it must reproduce the MuJoCo-fed rollout. Stated tolerance over 1.2 s:
    base position / joint positions 1e-9, u_FF 1e-8 N m, F* 1e-7 N (measured on the 3 s sway clip:
    1.4e-15 m, 3e-13 N m, 6e-12 N: float64 round-off, no drift)."""
    _, onnx_path, meta_path, clip = bundle
    cfg = dict(controller_hz=hz, steps=60, record_physics=True)
    mj = run_deploy(onnx_path, meta_path, clip, DeployCfg(model="mujoco", **cfg))
    km = run_deploy(onnx_path, meta_path, clip, DeployCfg(model="kinematic", **cfg))
    assert km.controller_ticks == mj.controller_ticks
    np.testing.assert_allclose(km.base.pos, mj.base.pos, atol=1e-9, rtol=0)
    np.testing.assert_allclose(km.base.quat, mj.base.quat, atol=1e-9, rtol=0)
    np.testing.assert_allclose(km.logs["q"], mj.logs["q"], atol=1e-9, rtol=0)
    np.testing.assert_allclose(km.physics["u_ff"], mj.physics["u_ff"], atol=1e-8, rtol=0)
    np.testing.assert_allclose(km.physics["F_star"], mj.physics["F_star"], atol=1e-7, rtol=0)
    assert np.abs(mj.physics["u_ff"]).max() > 1.0  # a real feedforward was compared


def test_deploy_records_physics_and_contact_forces(bundle):
    _, onnx_path, meta_path, clip = bundle
    res = run_deploy(onnx_path, meta_path, clip, DeployCfg(steps=5, record_physics=True))
    ph = res.physics
    assert ph["qpos"].shape == (50, 30) and ph["grf_z"].shape == (50, 2) and ph["tau"].shape == (50, 23)
    np.testing.assert_allclose(ph["time"], 0.002 * np.arange(50))
    # standing on both feet: the floor carries the robot's weight (independent of the controller's F*)
    assert ph["grf_z"][-10:].sum(-1).mean() == pytest.approx(31.614 * 9.81, rel=0.1)
    np.testing.assert_allclose(ph["tau"], ph["u"], atol=1e-9)  # gear 1: applied joint torque = ctrl


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        ({"model": "pinocchio"}, "DeployCfg.model must be one of"),
        ({"obs_delay_steps": -1}, "obs_delay_steps must be an int >= 0, got -1"),
        ({"physics_dt": 0.003}, "does not divide the policy step"),
        ({"pushes": ((0.1, (1.0, 2.0)),)}, "DeployCfg.pushes"),
    ],
)
def test_deploy_rejects_bad_options(bundle, kw, message):
    _, onnx_path, meta_path, clip = bundle
    with pytest.raises(ValueError, match=message):
        run_deploy(onnx_path, meta_path, clip, DeployCfg(steps=1, **kw))


REF_VEL = "env.observations.policy.ref_base_lin_vel_b.enabled=true"


def test_opt_in_reference_velocity_term_trains_exports_and_deploys(tmp_path):
    """The actor term beyond Table I (the reference trunk's velocity in the robot's trunk frame),
    switched on from the command line: the actor frame grows by 3 values (last), the metadata
    names it, the deploy loop computes it (numpy quaternions) as the env does (torch), the played
    env rebuilt from the checkpoint has it, and a deploy rollout runs. Off, the frame is Table I's."""
    from hybridmimic_rl.envs import observations as O
    from hybridmimic_rl.envs.terms import obs_dim
    from hybridmimic_rl.rl.policy import policy_env_cfg

    clip_path = make_sway_clip(tmp_path / "sway.npz")
    r = train_tiny(tmp_path, clip_path, extra=(REF_VEL,))
    env = r.env
    pol = env.cfg.observations.policy
    assert obs_dim(pol) == 4 * 23 + 6 + 3 and pol.ref_base_lin_vel_b.enabled
    assert obs_dim(type(pol)()) == 4 * 23 + 6  # the default: the paper's Table I
    ckpt = torch.load(tmp_path / "run" / "model_2.pt", weights_only=False)
    assert ckpt["actor_state_dict"]["mlp.0.weight"].shape[1] == env.cfg.observations.history * (98 + 3)
    _, play_cfg = policy_env_cfg(ckpt)
    play_pol = play_cfg.observations.policy
    assert play_pol.ref_base_lin_vel_b.enabled and obs_dim(play_pol) == 101

    onnx_path, meta_path = export_checkpoint(tmp_path / "run" / "model_2.pt", tmp_path / "exported")
    meta = load_metadata(meta_path)
    assert [n for n, _ in meta["observation"]["frame_terms"]][-1] == "ref_base_lin_vel_b"
    s = env.sim
    ref = {
        "joint_pos": env.ref.joint_pos[0].double().numpy(),
        "joint_vel": env.ref.joint_vel[0].double().numpy(),
        "base_lin_vel": env.ref.body_lin_vel_w[0, 0].double().numpy(),
    }
    frame = observation_frame(meta, ref, s.qpos[0].double().numpy(), s.qvel[0].double().numpy())
    env_frame = O.frame(env, pol)[0].double().numpy()
    np.testing.assert_allclose(frame, env_frame, atol=1e-5)
    del ref["base_lin_vel"]
    with pytest.raises(ValueError, match="ref_base_lin_vel_b"):
        observation_frame(meta, ref, s.qpos[0].double().numpy(), s.qvel[0].double().numpy())
    res = run_deploy(onnx_path, meta_path, load_clip(clip_path), DeployCfg(steps=10))
    assert np.all(np.isfinite(res.base.pos)) and res.base.pos.shape == (10, 3)
