"""MimicEnv on the mjc backend: shapes, rollouts, reference replay, terminations, bad input."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
from support import make_env

from hybridmimic_rl.envs import VARIANTS, MimicEnv, MimicEnvCfg
from hybridmimic_rl.envs import events as E
from hybridmimic_rl.motion import clip_from_trajectory
from robots.t1 import constants as C

ACTION_DIM = {"beyondmimic": 23, "hybrid": 54, "hybrid_fcs": 52, "hybrid_fcs_rtc": 29}  # Sec. V (i)-(iv)
TRACKING = ("anchor_pos", "anchor_ori", "body_pos", "body_ori", "body_lin_vel", "body_ang_vel")
BEYONDMIMIC_TERMS = (*TRACKING, "action_rate", "undesired_contacts")  # Table II, as the env computes them
HYBRID_TERMS = ("grf", "contact_state", "torque_limit", "centroidal_acc_lin", "centroidal_acc_ang")


@pytest.fixture(scope="module")
def clip(walking_clip):
    return walking_clip


@pytest.mark.parametrize("variant", VARIANTS)
def test_zero_action_episode_every_variant(clip, variant):
    env = make_env(clip, variant)
    obs = env.get_observations()
    assert env.num_actions == ACTION_DIM[variant]
    assert obs["policy"].shape == (2, 4 * (4 * 23 + 6)) and obs["critic"].shape == (2, 4 * (4 * 23 + 6 + 18))
    assert env.max_episode_length == 500
    names = BEYONDMIMIC_TERMS + (HYBRID_TERMS if variant != "beyondmimic" else ())
    assert env.reward_names == names
    seen_timeout = False
    for _ in range(int(clip.duration / env.dt) + 2):
        obs, rew, dones, extras = env.step(torch.zeros(2, env.num_actions))
        assert rew.shape == (2,) and dones.shape == (2,) and dones.dtype == torch.bool
        for x in (obs["policy"], obs["critic"], rew):
            assert bool(torch.isfinite(x).all())
        assert set(f"Reward/{k}" for k in names) <= set(extras["log"])
        seen_timeout |= bool(extras["time_outs"].any())
        if dones.any():
            assert any(k.startswith("Episode_Reward/") for k in extras["log"])
    assert seen_timeout  # the clip's end is a time-out
    assert bool(torch.isfinite(env.u).all()) and bool((env.u.abs() <= env.tau_limit + 1e-4).all())
    if variant != "beyondmimic":
        assert env.F_star.shape == (2, 2, 6) and bool(torch.isfinite(env.F_star).all())
        assert float(env.F_star[..., 2].sum(-1).mean()) > 0.5 * C.TOTAL_MASS * C.GRAVITY  # carries the robot
    if variant in ("hybrid_fcs", "hybrid_fcs_rtc"):
        assert set(env.w.flatten().tolist()) <= {0.0, 1.0}
    lay = env.layout()
    stops = sorted(v["stop"] for v in lay["actions"].values())
    assert stops[-1] == env.num_actions and lay["observations"]["policy"]["frame_dim"] == 98


def test_reference_replay_gives_max_tracking_reward(clip):
    env = make_env(clip, "hybrid", events__enabled=False, command__fixed_start_phase=0.0)
    for _ in range(10):
        env.step(torch.zeros(2, env.num_actions))
        qpos, qvel = E.reference_qpos_qvel(env.ref)
        env.sim.reset(torch.arange(2), qpos, qvel)
        env.refresh_reference()
        _, terms = env.reward_terms(scale=1.0)
        for k in TRACKING:
            w = getattr(env.cfg.rewards, k).weight
            assert float(terms[k].min()) > 0.97 * w, (k, terms[k])
        assert not any(bool(v.any()) for v in env.termination_terms().values())


def test_terminations_fire_and_feed_adaptive_sampling(clip):
    env = make_env(clip, "beyondmimic", terminations__anchor_height__params={"threshold": -1.0})
    _, _, dones, extras = env.step(torch.zeros(2, env.num_actions))
    assert dones.all() and not extras["time_outs"].any()
    assert float(extras["log"]["Episode_Termination/anchor_height"]) == 2.0
    assert float(env.sampler.failed_count.sum()) > 0.0
    assert env.episode_length_buf.tolist() == [0, 0]  # reset


def test_physics_failure_is_reset_and_counted(clip):
    env = make_env(clip, "hybrid")
    env.sim.datas[1].qvel[:] = np.nan  # corrupt world 1 behind the env's back
    obs, rew, dones, extras = env.step(torch.zeros(2, env.num_actions))
    assert dones[1] and extras["log"]["Metrics/physics_failures_total"] == 1.0
    assert float(extras["log"]["Episode_Termination/physics_failure"]) == 1.0
    assert bool(torch.isfinite(obs["policy"]).all()) and bool(torch.isfinite(rew).all())
    obs, rew, _, _ = env.step(torch.zeros(2, env.num_actions))
    assert bool(torch.isfinite(obs["policy"]).all()) and bool(torch.isfinite(rew).all())


def test_play_like_config_starts_at_phase_zero_without_noise(clip):
    env = make_env(
        clip, "hybrid_fcs", events__enabled=False, command__fixed_start_phase=0.0, terminations__enabled=False
    )
    assert env.phase_s.tolist() == [0.0, 0.0]
    np.testing.assert_allclose(env.sim.qpos[:, 7:].numpy(), np.tile(clip.joint_pos[0], (2, 1)), atol=1e-6)
    obs = env.get_observations()["policy"]
    assert torch.equal(obs[0], obs[1])  # no noise, same start


def test_startup_randomisation(clip):
    env = make_env(clip, "beyondmimic")
    d = np.stack([m.body_ipos[1] for m in env.sim.models]) - env.sim.mj_model.body_ipos[1]
    assert np.abs(d).max() <= 0.025 + 1e-7 and np.abs(d).max() > 0
    mu = np.array([m.geom_friction[env.sim.idx.foot_geoms[0][0], 0] for m in env.sim.models])
    assert ((mu >= 0.3) & (mu <= 1.6)).all()


def test_bad_inputs(clip):
    env = make_env(clip, "hybrid")
    with pytest.raises(ValueError, match="shape"):
        env.step(torch.zeros(2, 23))
    a = torch.zeros(2, env.num_actions)
    a[0, 5] = float("nan")
    with pytest.raises(ValueError, match="NaN"):
        env.step(a)
    names = list(clip.joint_names)
    names[0], names[1] = names[1], names[0]
    with pytest.raises(ValueError, match="joints do not match"):
        MimicEnv(MimicEnvCfg(num_envs=1), clip=dataclasses.replace(clip, joint_names=tuple(names)))
    with pytest.raises(ValueError, match="variant"):
        MimicEnv(MimicEnvCfg(num_envs=1, variant="pd"), clip=clip)
    with pytest.raises(ValueError, match="unknown body"):
        MimicEnv(
            MimicEnvCfg(
                num_envs=1, rewards=dataclasses.replace(MimicEnvCfg().rewards, tracked_bodies=("Torso",))
            ),
            clip=clip,
        )


@pytest.mark.parametrize("variant", ["hybrid", "hybrid_fcs_rtc"])
def test_standing_zero_action_controller_predicts_sim_grf(variant):
    """Standing clip, zero action: the robot stands, F* matches the simulator's foot wrench (GRF
    reward ~ 1), sum F*_z = m g, and the commanded centroidal acceleration is ~0."""
    frames = 60
    clip = clip_from_trajectory(
        np.tile([0.0, 0.0, C.DEFAULT_BASE_HEIGHT], (frames, 1)),
        np.tile([1.0, 0.0, 0.0, 0.0], (frames, 1)),
        np.tile(C.DEFAULT_JOINT_POS, (frames, 1)),
        50.0,
    )
    env = make_env(clip, variant, num_envs=1, events__enabled=False, command__fixed_start_phase=0.0)
    for _ in range(40):
        _, _, dones, extras = env.step(torch.zeros(1, env.num_actions))
        assert not dones.any()
    assert abs(float(env.sim.qpos[0, 2]) - C.DEFAULT_BASE_HEIGHT) < 0.01
    mg = float(env.sim.total_mass[0]) * C.GRAVITY
    assert float(env.F_star[0, :, 2].sum()) == pytest.approx(mg, rel=1e-3)
    np.testing.assert_allclose(env.F_star[0, :, :3].numpy(), env.sim.foot_wrench[0, :, :3].numpy(), atol=2.0)
    assert float(extras["log"]["Reward/grf"]) > 0.9 * 0.15 * env.dt
    assert float(env.xddot_cmd.abs().max()) < 0.05


def test_a_new_reward_and_observation_term_take_one_function_and_one_entry(clip):
    """docs/INTERFACES.md's worked example: a config subclass with one new entry each is all the
    env needs (logged reward, frame size, layout, noise vector follow)."""
    from hybridmimic_rl.envs import rewards as R
    from hybridmimic_rl.envs.config import PolicyObsCfg, RewardsCfg
    from hybridmimic_rl.envs.terms import ObsTerm, RewardTerm
    from hybridmimic_rl.math.quat import projected_gravity

    def upright(env, sigma: float) -> torch.Tensor:
        g = projected_gravity(env.sim.body_quat_w[:, 0])
        return R.exp_kernel((1.0 + g[:, 2]).square(), sigma)

    def phase(env) -> torch.Tensor:
        return (env.phase_s / env.motion.duration).unsqueeze(-1)

    @dataclasses.dataclass
    class Rewards(RewardsCfg):
        upright: RewardTerm = dataclasses.field(
            default_factory=lambda: RewardTerm(upright, 0.2, {"sigma": 0.3}, "regularisation")
        )

    @dataclasses.dataclass
    class PolicyObs(PolicyObsCfg):
        phase: ObsTerm = dataclasses.field(default_factory=lambda: ObsTerm(phase, 1))

    cfg = MimicEnvCfg(num_envs=2, variant="hybrid", backend="mjc")
    cfg.rewards, cfg.observations.policy = Rewards(), PolicyObs()
    env = MimicEnv(cfg, clip=clip)
    assert env.reward_names[-1] == "upright" and "upright" in env.reward_names
    assert env.get_observations()["policy"].shape == (2, 4 * (4 * 23 + 6 + 1))
    assert env.layout()["observations"]["policy"]["frame"]["phase"] == [98, 99]
    _, _, _, extras = env.step(torch.zeros(2, env.num_actions))
    up = extras["log"]["Reward/upright"]
    assert 0.0 < float(up) <= 0.2 * env.dt + 1e-9  # weight x dt x exp(...) of a near-upright trunk
    frame = env.get_observations()["policy"].view(2, 4, 99)[:, -1]
    torch.testing.assert_close(frame[:, 98], env.phase_s / env.motion.duration)


def test_fcs_schedule_is_reference_foot_height():
    """FCS (paper Fig. 4 caption): contact where the reference foot is below 0.007 m; the sole-speed
    condition of the clip's own labels is an option (ControllerCfg.fcs_contact_speed), off."""
    from hybridmimic_rl.motion.clip import contact_schedule

    T, fps = 40, 50.0
    t = np.arange(T) / fps
    root = np.stack([0 * t, 0 * t, 0 * t + C.DEFAULT_BASE_HEIGHT], -1)
    root[10:20, 2] += 0.02  # both feet 2 cm up: swing
    root[25:35, 0] = 0.8 * (t[25:35] - t[25])  # sliding at 0.8 m/s on the floor: low but fast
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (T, 1))
    clip = clip_from_trajectory(root, quat, np.tile(C.DEFAULT_JOINT_POS, (T, 1)), fps)
    fcs = contact_schedule(clip)
    assert (fcs[10:20] == 0).all() and (fcs[26:34] == 1).all() and (fcs[:9] == 1).all()
    assert (clip.contact[26:34] == 0).all()  # the clip's own labels also ask for a slow sole
    np.testing.assert_array_equal(contact_schedule(clip, contact_speed=0.3)[26:34], 0.0)
    env = make_env(clip, "hybrid_fcs", events__enabled=False)
    np.testing.assert_array_equal(env.motion.contact.numpy(), fcs)
    # the deploy loop follows the same rule from the exported metadata
    from hybridmimic_rl.eval.deploy_io import fcs_schedule

    meta = {"controller": {"fcs": True, "fcs_contact_height": 0.007, "fcs_contact_speed": None}}
    np.testing.assert_array_equal(fcs_schedule(meta, clip), fcs)
    assert fcs_schedule({"controller": {"fcs": False}}, clip) is None
    assert fcs_schedule({"controller": None}, clip) is None


def test_critic_reads_clean_baseline_and_privileged_history(clip):
    """Table I's asymmetric critic: the actor's frames carry Table III's noise, the critic's do not;
    both are stacked over the same 4 steps."""
    from hybridmimic_rl.envs import observations as O

    env = make_env(clip, "hybrid", events__push_interval_s=(100.0, 200.0))
    for _ in range(3):
        obs, *_ = env.step(torch.zeros(2, env.num_actions))
    oc = env.cfg.observations
    clean = O.frame(env, oc.policy)
    actor_last = obs["policy"].view(2, 4, 98)[:, -1]
    critic_last = obs["critic"].view(2, 4, 116)[:, -1]
    torch.testing.assert_close(critic_last[:, :98], clean)
    torch.testing.assert_close(critic_last[:, 98:], O.frame(env, oc.critic))
    noise = (actor_last - clean).abs()
    assert float(noise[:, :46].max()) == 0.0 and float(noise[:, 46:].max()) > 0.0  # reference terms: no noise
    assert bool((noise <= env.noise_half_width + 1e-6).all())
