"""MimicEnv on the warp backend (Warp's cpu device, 2 worlds): rollouts and the fused kernel hook."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from hybridmimic_rl.envs import VARIANTS, MimicEnv, MimicEnvCfg
from hybridmimic_rl.motion import clip_from_trajectory
from robots.t1 import constants as C


@pytest.fixture(scope="module")
def clip():
    frames, fps = 12, 50.0
    t = np.arange(frames) / fps
    jp = np.tile(C.DEFAULT_JOINT_POS, (frames, 1))
    jp[:, C.JOINT_NAMES.index("Left_Shoulder_Pitch")] += 0.3 * np.sin(2 * np.pi * t)
    root = np.tile([0.0, 0.0, C.DEFAULT_BASE_HEIGHT], (frames, 1))
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (frames, 1))
    return clip_from_trajectory(root, quat, jp, fps)


def warp_env(clip, variant: str, **controller) -> MimicEnv:
    cfg = MimicEnvCfg(num_envs=2, variant=variant, backend="warp", device="cpu")
    for k, v in controller.items():
        setattr(cfg.controller, k, v)
    return MimicEnv(cfg, clip=clip)


@pytest.mark.parametrize("variant", VARIANTS)
def test_warp_zero_action_episode(clip, variant):
    env = warp_env(clip, variant)
    timeouts, support = 0, []
    for _ in range(int(clip.duration / env.dt) + 2):
        obs, rew, dones, extras = env.step(torch.zeros(2, env.num_actions))
        for x in (obs["policy"], obs["critic"], rew, env.u):
            assert bool(torch.isfinite(x).all())
        timeouts += int(extras["time_outs"].sum())
        support += env.F_star[~dones, :, 2].sum(-1).tolist()  # a reset zeroes the done worlds' F*
    assert timeouts >= 1
    if variant != "beyondmimic":  # the controller carries the robot's weight (median over steps)
        assert float(np.median(support)) > 0.5 * C.TOTAL_MASS * C.GRAVITY


def test_fused_warp_kernel_hook_matches_torch_hook(clip):
    """The graph-capturable hook (fused kernel, in-place ops) gives the torch controller's result."""
    envs = []
    for kernel in ("torch", "warp"):
        env = warp_env(clip, "hybrid", kernel=kernel)
        env.cfg.events.enabled = False  # no per-step controller noise draws: identical inputs
        envs.append(env)
    assert envs[0].controller.warp is None and envs[1].controller.warp is not None
    a = 0.3 * torch.randn(2, envs[0].num_actions, generator=torch.Generator().manual_seed(0))
    for _ in range(2):
        outs = [env.step(a) for env in envs]
    ta, wa = envs
    np.testing.assert_allclose(wa.F_star.numpy(), ta.F_star.numpy(), rtol=1e-3, atol=0.5)
    np.testing.assert_allclose(wa.u.numpy(), ta.u.numpy(), rtol=1e-3, atol=0.05)
    np.testing.assert_allclose(wa.xddot_cmd.numpy(), ta.xddot_cmd.numpy(), rtol=1e-3, atol=1e-3)
    np.testing.assert_allclose(outs[1][0]["critic"].numpy(), outs[0][0]["critic"].numpy(), atol=1e-3)


def test_warp_nan_world_is_reset(clip):
    env = warp_env(clip, "hybrid")
    env.sim.qvel[1, 10] = float("nan")  # corrupt world 1 through the zero-copy view
    obs, rew, dones, extras = env.step(torch.zeros(2, env.num_actions))
    assert dones.tolist() == [False, True] and extras["log"]["Metrics/physics_failures_total"] == 1.0
    assert bool(torch.isfinite(obs["policy"]).all()) and bool(torch.isfinite(rew).all())
    obs, rew, _, _ = env.step(torch.zeros(2, env.num_actions))
    assert bool(torch.isfinite(obs["policy"]).all()) and bool(torch.isfinite(env.sim.qpos).all())
