"""Task registry: ids (one per clip and variant), configs (Table IV), construction, errors."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import torch

import tasks
from hybridmimic_rl.motion import clip_from_trajectory, save_clip
from hybridmimic_rl.motion.library import mocap_motions
from hybridmimic_rl.rl.config import runner_dict
from robots.t1 import constants as C

# the paper's seven motions (+ ArmWave, the CPU profile's clip) keep their names and built-in clips
PAPER = {
    "Walk": "walk",
    "Sidestep": "sidestep",
    "Backstep": "backstep",
    "Kick": "kick",
    "WalkToKneel": "walk_to_kneel",
    "RunCircle": "run_circle",
    "Jump": "jump",
    "ArmWave": "arm_wave",
}
MOCAP_PRESENT = ("BackstepCMU", "JumpCMU", "KickCMU", "RunCircleCMU", "SidestepCMU", "WalkCMU")
SETS = {"Locomotion": "locomotion", "Paper7": "paper7"}  # the built-in motion sets (data/motion_sets)
VARIANTS = ("BeyondMimic", "Hybrid", "Hybrid-FCS", "Hybrid-FCS-RTC")


def mocap_name(stem: str) -> str:
    """``run_circle_cmu`` -> ``RunCircleCMU`` (the documented rule, written out independently)."""
    *motion, source = stem.split("_")
    return "".join(p.capitalize() for p in motion) + source.upper()


@pytest.fixture(scope="module")
def clip_file(tmp_path_factory):
    frames, fps = 8, 50.0
    t = np.arange(frames) / fps
    jp = np.tile(C.DEFAULT_JOINT_POS, (frames, 1))
    jp[:, C.JOINT_NAMES.index("Waist")] += 0.2 * np.sin(2 * np.pi * t)
    clip = clip_from_trajectory(
        np.tile([0.0, 0.0, C.DEFAULT_BASE_HEIGHT], (frames, 1)),
        np.tile([1.0, 0.0, 0.0, 0.0], (frames, 1)),
        jp,
        fps,
    )
    return save_clip(clip, tmp_path_factory.mktemp("clips") / "tiny.npz")


def test_ids_one_per_clip_and_variant():
    expected = dict(PAPER) | {mocap_name(m): m for m in mocap_motions()} | SETS
    assert set(MOCAP_PRESENT) <= set(expected)  # at least these mocap clips are committed
    ids = tasks.list_tasks()
    base = [f"T1-{m}-{v}" for m in expected for v in VARIANTS]
    assert len(ids) == len(set(ids)) == 8 * len(expected)  # clips and sets x 4 variants x {train, play}
    assert set(ids) == set(base) | {b + "-Play" for b in base}
    for name, motion in expected.items():  # the clip each task tracks
        for task_id in (f"T1-{name}-Hybrid", f"T1-{name}-BeyondMimic-Play"):
            assert tasks.get_cfgs(task_id)[0].command.motion == motion, task_id
    assert tasks.MOTIONS == expected and set(tasks.SETS) == set(SETS)
    out = subprocess.run([sys.executable, "-m", "tasks"], capture_output=True, text=True, check=True).stdout
    assert out.split() == ids


def test_unknown_id_lists_close_matches():
    with pytest.raises(KeyError, match="did you mean T1-Kick-Hybrid"):
        tasks.get_cfgs("T1-Kick-Hybird")
    with pytest.raises(KeyError, match="unknown task 'CartPole-v1'.*ext=MODULE"):
        tasks.make("CartPole-v1")  # a gymnasium env, not a task


def test_configs_follow_the_paper():
    env_cfg, agent = tasks.get_cfgs("T1-Kick-Hybrid-FCS-RTC")
    assert env_cfg.variant == "hybrid_fcs_rtc" and env_cfg.command.motion == "kick"
    assert env_cfg.num_envs == 8192 and env_cfg.terminations.max_episode_s == 10.0
    assert env_cfg.events.enabled and env_cfg.terminations.enabled and env_cfg.command.adaptive
    d = runner_dict(agent)
    alg = d["algorithm"]
    assert (alg["learning_rate"], alg["schedule"], alg["desired_kl"], alg["value_loss_coef"]) == (
        1e-3,
        "adaptive",
        0.01,
        1.0,
    )
    assert (alg["entropy_coef"], alg["clip_param"], alg["gamma"], alg["lam"]) == (0.005, 0.2, 0.99, 0.95)
    assert (alg["num_learning_epochs"], alg["num_mini_batches"], alg["max_grad_norm"]) == (5, 4, 1.0)
    assert d["num_steps_per_env"] == 24
    assert d["actor"]["hidden_dims"] == d["critic"]["hidden_dims"] == [1024, 512, 256, 256]
    assert d["actor"]["obs_normalization"] and d["critic"]["obs_normalization"]
    assert d["obs_groups"] == {"actor": ["policy"], "critic": ["critic"]}
    play, _ = tasks.get_cfgs("T1-Kick-Hybrid-FCS-RTC-Play")
    assert not play.events.enabled and not play.observations.noise and not play.terminations.enabled
    assert play.command.fixed_start_phase == 0.0
    a, _ = tasks.get_cfgs("T1-Walk-Hybrid")
    b, _ = tasks.get_cfgs("T1-Walk-Hybrid")
    a.rewards.grf.weight = 9.0
    assert b.rewards.grf.weight == 0.15  # fresh configs, no shared state


@pytest.mark.parametrize("play", ["", "-Play"])
@pytest.mark.parametrize("variant", VARIANTS)
def test_tasks_construct(clip_file, variant, play):
    """Each variant, train and Play (the other clips: the spec / config round trip of test_tasks_gym)."""
    task_id = f"T1-Kick-{variant}{play}"
    env = tasks.make(task_id, num_envs=1, backend="mjc", motion=str(clip_file))
    obs = env.get_observations()
    assert obs["policy"].shape == (1, 392) and obs["critic"].shape == (1, 4 * 116)
    dims = {"beyondmimic": 23, "hybrid": 54, "hybrid_fcs": 52, "hybrid_fcs_rtc": 29}
    assert env.num_actions == dims[env.variant], task_id
    assert env.spec.id == task_id and env.unwrapped is env
    if play:
        assert env.phase_s.tolist() == [0.0]


def test_overrides_and_errors(clip_file):
    env = tasks.make("T1-Walk-Hybrid", num_envs=1, motion=str(clip_file), **{"rewards.grf.weight": 0.3})
    assert env.cfg.rewards.grf.weight == 0.3
    with pytest.raises(KeyError, match="rewards.gfr"):
        tasks.make("T1-Walk-Hybrid", num_envs=1, motion=str(clip_file), **{"rewards.gfr.weight": 0.3})
    with pytest.raises(FileNotFoundError):
        tasks.make("T1-Walk-Hybrid", num_envs=1, motion="/nonexistent/clip.npz")


def test_runner_trains_one_iteration(clip_file):
    from rsl_rl.runners import OnPolicyRunner

    env = tasks.make("T1-Walk-Hybrid", num_envs=2, motion=str(clip_file))
    _, agent = tasks.get_cfgs("T1-Walk-Hybrid")
    d = runner_dict(agent)
    d["num_steps_per_env"] = 4
    d["algorithm"]["num_mini_batches"] = 1
    d["algorithm"]["num_learning_epochs"] = 1
    runner = OnPolicyRunner(env, d, log_dir=None, device="cpu")
    runner.learn(1)
    obs = env.get_observations()
    with torch.inference_mode():
        act = runner.alg.act(obs)
    assert act.shape == (2, 54) and bool(torch.isfinite(act).all())
