"""The opt-in critic terms beyond Table I (``CriticObsCfg.ref_vel_w``, ``clip_phase``): off by
default (the critic frame is Table I's 98 + 18 values); switched on, they follow ``R`` in the critic
frame and carry the reference trunk's world velocity and the clip phase, checked against the
hand-made clip's known velocity and the env's own phase clock. The actor's frame is unchanged."""

from __future__ import annotations

import torch
from support import make_env, short_clip

from hybridmimic_rl.envs.config import CriticObsCfg, PolicyObsCfg
from hybridmimic_rl.envs.terms import obs_dim


def test_default_critic_frame_is_table_one():
    assert obs_dim(CriticObsCfg()) == 18
    assert obs_dim(PolicyObsCfg()) == 98


def test_opt_in_critic_terms_hand_made():
    # short_clip: the root moves +0.2 m/s along x while yawing at 0.3 rad/s, 16 frames at 50 fps
    env = make_env(
        short_clip(),
        observations__critic__ref_vel_w__enabled=True,
        observations__critic__clip_phase__enabled=True,
    )
    oc = env.cfg.observations
    assert obs_dim(oc.critic) == 18 + 7 and obs_dim(oc.policy) == 98
    obs, _, _, _ = env.step(torch.zeros(env.num_envs, env.num_actions))
    assert obs["policy"].shape[1] == oc.history * 98
    assert obs["critic"].shape[1] == oc.history * (98 + 25)
    last = obs["critic"].view(env.num_envs, oc.history, 98 + 25)[:, -1]
    v_ref, phase = last[:, -7:-1], last[:, -1]
    want_v = torch.tensor([0.2, 0.0, 0.0, 0.0, 0.0, 0.3]).expand_as(v_ref)
    torch.testing.assert_close(v_ref, want_v, atol=2e-3, rtol=0.0)
    duration = (16 - 1) / 50.0
    torch.testing.assert_close(phase, (env.phase_s / duration).clamp(0.0, 1.0))
    assert bool(((phase >= 0.0) & (phase <= 1.0)).all())
