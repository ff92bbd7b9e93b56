"""train.py glue on the real MimicEnv (mjc backend, 2 envs, tiny network): overrides, PPO, resume."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from support import TASK, tiny_args, train_tiny

from hybridmimic_rl.rl.checkpoint import CheckpointError, load_checkpoint
from hybridmimic_rl.rl.overrides import OverrideError
from hybridmimic_rl.rl.train_cli import build_setup, run_training
from robots.t1 import constants as C


@pytest.fixture(scope="module")
def clip(sway_clip_path) -> str:
    return sway_clip_path


@pytest.fixture(scope="module")
def run2(tmp_path_factory, clip):
    d = tmp_path_factory.mktemp("train")
    return train_tiny(d, clip), d


def test_two_ppo_iterations_on_hybrid_task(run2):
    r, d = run2
    assert r.status == "done" and r.current_learning_iteration == 2
    assert [h["iteration"] for h in r.history] == [1, 2]
    assert all(np.isfinite(h["loss_value"]) and np.isfinite(h["loss_surrogate"]) for h in r.history)
    ck = load_checkpoint(d / "run" / "model_2.pt")
    assert ck["infos"]["task_id"] == TASK and ck["infos"]["variant"] == "hybrid"
    assert ck["infos"]["env_cfg"]["num_envs"] == 2 and ck["infos"]["env_cfg"]["backend"] == "mjc"
    assert ck["infos"]["agent_cfg"]["actor"]["hidden_dims"] == [32, 32]
    assert ck["infos"]["agent_cfg"]["obs_groups"] == {"actor": ["policy"], "critic": ["critic"]}
    assert ck["infos"]["env_layout"]["num_actions"] == 54
    # Asymmetric actor-critic with empirical normalisation: critic sees policy + privileged terms.
    a_in = ck["actor_state_dict"]["mlp.0.weight"].shape[1]
    c_in = ck["critic_state_dict"]["mlp.0.weight"].shape[1]
    assert (a_in, c_in) == (4 * 98, 4 * (98 + 18))  # critic: clean baseline + privileged, 4 frames
    assert int(ck["actor_state_dict"]["obs_normalizer.count"]) == 2 * 8 * 2
    # TensorBoard event file with the reward terms (extras["log"]).
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    ev = EventAccumulator(str(d / "run"))
    ev.Reload()
    tags = set(ev.Tags()["scalars"])
    for term in ("anchor_pos", "body_pos", "grf", "contact_state", "torque_limit", "centroidal_acc_lin"):
        assert f"Reward/{term}" in tags, sorted(tags)
    assert "Loss/learning_rate" in tags and "Perf/total_fps" in tags and "Train/mean_step_reward" in tags
    # The progress line's step reward is the rollout's mean reward per env step (sum of the terms).
    step_rew = [s.value for s in ev.Scalars("Train/mean_step_reward")]
    terms = [k for k in tags if k.startswith("Reward/")]
    per_it = [sum(ev.Scalars(k)[i].value for k in terms) for i in range(2)]
    np.testing.assert_allclose(step_rew, [h["mean_step_reward"] for h in r.history], rtol=1e-6)
    np.testing.assert_allclose(step_rew, per_it, rtol=1e-4, atol=1e-6)  # = the sum of the reward terms
    # "tracking" = the rollout's mean per-step sum of the six BeyondMimic tracking terms.
    from hybridmimic_rl.envs.config import TRACKING_TERMS

    track = [sum(ev.Scalars(f"Reward/{k}")[i].value for k in TRACKING_TERMS) for i in range(2)]
    np.testing.assert_allclose(track, [h["tracking_per_step"] for h in r.history], rtol=1e-4, atol=1e-7)
    assert "Train/tracking_per_step" in tags and "Train/falls_per_1k_steps" in tags
    assert all(0.0 <= h["falls_per_1k_steps"] <= 1000.0 for h in r.history)


def test_resume_continues_iteration_lr_and_normaliser(run2, tmp_path, clip):
    r1, d = run2
    path = d / "run" / "model_2.pt"
    setup = build_setup(tiny_args(clip, tmp_path / "logs", iters=1, extra=(f"resume={path}",)), cuda=False)
    from hybridmimic_rl.rl.runner import HybridRunner

    orig_learn = HybridRunner.learn
    seen = {}

    def spy(self, n, init_at_random_ep_len=False):  # state right after loading, before training
        seen["it"] = self.current_learning_iteration
        seen["lr"] = self.alg.learning_rate
        seen["mean"] = self.alg.actor.obs_normalizer._mean.clone()
        seen["count"] = int(self.alg.actor.obs_normalizer.count)
        return orig_learn(self, n, init_at_random_ep_len)

    HybridRunner.learn = spy
    try:
        r2 = run_training(setup, log_dir=tmp_path / "run")
    finally:
        HybridRunner.learn = orig_learn
    assert seen["it"] == 2 and seen["lr"] == r1.alg.learning_rate
    torch.testing.assert_close(seen["mean"], r1.alg.actor.obs_normalizer._mean, rtol=0, atol=0)
    assert seen["count"] == int(r1.alg.actor.obs_normalizer.count)
    assert r2.history[0]["iteration"] == 3 and (tmp_path / "run" / "model_3.pt").is_file()


def test_resume_from_other_variant_or_corrupt_file_fails_clearly(run2, tmp_path, clip):
    _, d = run2
    path = d / "run" / "model_2.pt"
    setup = build_setup(
        tiny_args(clip, tmp_path, task="T1-Walk-BeyondMimic", extra=(f"resume={path}",)), cuda=False
    )
    with pytest.raises(CheckpointError, match="variant 'hybrid'"):
        run_training(setup, log_dir=tmp_path / "x")
    setup = build_setup(
        tiny_args(clip, tmp_path, task="T1-Kick-Hybrid", extra=(f"resume={path}",)), cuda=False
    )
    with pytest.raises(CheckpointError, match="trained on task 'T1-Walk-Hybrid'"):
        run_training(setup, log_dir=tmp_path / "y")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    setup = build_setup(tiny_args(clip, tmp_path, extra=(f"resume={bad}",)), cuda=False)
    with pytest.raises(CheckpointError, match="cannot be read"):
        run_training(setup, log_dir=tmp_path / "z")


@pytest.mark.parametrize(
    ("arg", "match"),
    [
        ("algorithm.learning_rat=1e-3", "unknown override key 'algorithm.learning_rat'.*learning_rate"),
        ("algorithm.learning_rate=fast", "algorithm.learning_rate='fast': expected a value of type float"),
        ("num_envs=2.5", "env.num_envs='2.5': expected a value of type int"),
        ("env.rewards.grf.weigth=1", "unknown override key 'env.rewards.grf.weigth'"),
        ("env.observations.noise=maybe", "expected a value of type bool"),
        ("max_iterations=ten", "max_iterations='ten': expected a value of type int"),
        ("task=T1-Fly-Hybrid", "unknown task 'T1-Fly-Hybrid'"),
        ("bogus", "not of the form key=value"),
        ("algorithm=3", "names a config section"),
    ],
)
def test_override_errors_name_the_key(arg, match):
    with pytest.raises(OverrideError, match=match):
        build_setup([arg] if arg.startswith("task=") else ["task=T1-Walk-Hybrid", arg], cuda=False)


def test_overrides_are_typed_and_cpu_profile_applies():
    s = build_setup(
        [
            "task=T1-Kick-Hybrid",
            "algorithm.learning_rate=3e-4",
            "env.rewards.grf.weight=0.2",
            "actor.hidden_dims=[64,64]",
            "seed=7",
            "save_interval=5",
        ],
        cuda=False,
    )
    assert s.agent_cfg.algorithm.learning_rate == 3e-4 and s.env_cfg.rewards.grf.weight == 0.2
    assert s.agent_cfg.actor.hidden_dims == (64, 64) and s.agent_cfg.critic.hidden_dims == (256, 128, 128)
    assert s.env_cfg.seed == 7 and s.agent_cfg.save_interval == 5
    assert s.env_cfg.backend == "mjc" and s.env_cfg.num_envs == 64 and s.opts.device == "cpu"
    assert s.agent_cfg.algorithm.num_mini_batches == 1
    assert s.agent_cfg.actor.distribution_cfg.init_std == 0.3 and s.agent_cfg.max_iterations == 100
    d = build_setup(["max_iterations=3", "actor.distribution_cfg.init_std=1.0"], cuda=False)  # user wins
    assert d.agent_cfg.max_iterations == 3 and "max_iterations" not in d.applied
    assert d.agent_cfg.actor.distribution_cfg.init_std == 1.0 and d.env_cfg.num_envs == 64
    g = build_setup([], cuda=True)  # on a GPU machine: the task's own sizes on cuda + warp
    assert g.opts.task == "T1-Kick-Hybrid" and g.env_cfg.backend == "warp" and g.env_cfg.device == "cuda"
    assert g.env_cfg.num_envs == 8192 and g.agent_cfg.actor.hidden_dims == (1024, 512, 256, 256)
    assert g.agent_cfg.actor.distribution_cfg.init_std == 1.0 and g.agent_cfg.algorithm.schedule == "adaptive"
    assert g.agent_cfg.algorithm.learning_rate == 1e-3 and g.agent_cfg.max_iterations == 15000
    # no task on a CPU-only machine: the embedded default with the CPU demo settings on top
    e = build_setup([], cuda=False)
    assert e.opts.task == "T1-ArmWave-BeyondMimic" and e.env_cfg.command.motion == "arm_wave"
    assert e.agent_cfg.algorithm.entropy_coef == 0.0 and e.agent_cfg.max_iterations == 250
    np.testing.assert_allclose(e.env_cfg.actions.joint_pos_scale, 10 * C.ACTION_SCALE_BEYONDMIMIC, rtol=1e-5)
    assert e.env_cfg.backend == "mjc" and e.env_cfg.num_envs == 64
    # a task given on the CPU: the CPU sizes only, the task's own action scale and entropy bonus
    assert s.agent_cfg.algorithm.entropy_coef == 0.005
    np.testing.assert_allclose(s.env_cfg.actions.joint_pos_scale, C.ACTION_SCALE_BEYONDMIMIC, rtol=1e-6)
    u = build_setup(["algorithm.entropy_coef=0.01"], cuda=False)  # user wins over the demo too
    assert u.agent_cfg.algorithm.entropy_coef == 0.01 and u.agent_cfg.max_iterations == 250


def test_ctrl_c_on_train_py_leaves_a_complete_checkpoint(tmp_path, clip):
    """SIGINT to a real ``python train.py`` run: checkpoint of the last iteration, no temp file, rc 0."""
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    args = tiny_args(clip, tmp_path / "logs", iters=100000, extra=("run_name=sigint",))
    proc = subprocess.Popen(
        [sys.executable, str(root / "train.py"), *args],
        cwd=root,
        text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )
    lines, t0 = [], time.time()
    while time.time() - t0 < 240:
        line = proc.stdout.readline()
        lines.append(line)
        if line.startswith("[train] it     2/") or (not line and proc.poll() is not None):
            break
    if proc.poll() is not None:
        pytest.fail("train.py exited early:\n" + "".join(lines))
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=240)
    out = "".join(lines) + out
    assert proc.returncode == 0, out
    assert "[train] interrupted: last checkpoint" in out, out
    run_dirs = list((tmp_path / "logs").glob("*/*_sigint"))
    assert len(run_dirs) == 1, out
    ckpts = sorted(run_dirs[0].glob("model_*.pt"))
    assert ckpts and not list(run_dirs[0].glob("*.tmp")), out
    ck = load_checkpoint(ckpts[-1])
    assert ck["iter"] >= 2 and ck["infos"]["task_id"] == TASK


def test_checkpoint_keeps_the_sampler_state_and_resume_restores_it(run2, tmp_path, clip, capsys):
    """A resumed run starts episodes from the saved failure statistics (no uniform transient); a
    checkpoint of another clip (other bins) is resumed with a fresh sampler, said in one line."""
    r1, d = run2
    ckpt = torch.load(d / "run" / "model_2.pt", weights_only=True)
    saved = ckpt["env_state"]["sampler"]
    torch.testing.assert_close(saved["failed_count"], r1.env.sampler.failed_count.cpu(), rtol=0, atol=0)
    assert saved["clip_bins"].tolist() == list(r1.env.sampler.clip_bins)
    counts = torch.arange(1.0, 1.0 + saved["failed_count"].numel()) / 10  # a hand-made failure history
    saved["failed_count"] = counts
    path = tmp_path / "with_failures.pt"
    torch.save(ckpt, path)
    from hybridmimic_rl.rl.runner import HybridRunner

    orig_learn, seen = HybridRunner.learn, {}

    def spy(self, n, init_at_random_ep_len=False):
        seen["failed_count"] = self.env.sampler.failed_count.clone()
        seen["phase_s"], seen["bin_s"] = self.env.phase_s.clone(), self.env.cfg.command.bin_s
        return orig_learn(self, n, init_at_random_ep_len)

    HybridRunner.learn = spy
    try:
        setup = build_setup(
            tiny_args(clip, tmp_path / "logs", iters=1, extra=(f"resume={path}",)), cuda=False
        )
        run_training(setup, log_dir=tmp_path / "run")
        torch.testing.assert_close(seen["failed_count"], counts, rtol=0, atol=0)
        # the first episodes are drawn from the restored statistics, not the empty sampler's: all
        # the failures in the last bin (the forward kernel reaches no other: it stops at the clip's
        # end), so every env starts in it, up to the uniform floor's share (< 1e-5 here)
        last = saved["failed_count"].numel() - 1
        saved["failed_count"] = torch.zeros(last + 1)
        saved["failed_count"][last] = 1e5
        torch.save(ckpt, path)
        setup = build_setup(
            tiny_args(clip, tmp_path / "logs1", iters=1, extra=(f"resume={path}",)), cuda=False
        )
        run_training(setup, log_dir=tmp_path / "run1")
        assert torch.all(seen["phase_s"] >= last * seen["bin_s"]), seen["phase_s"]
        saved["clip_bins"] = torch.tensor([99])
        bad = tmp_path / "other_bins.pt"
        torch.save(ckpt, bad)
        capsys.readouterr()
        setup = build_setup(
            tiny_args(clip, tmp_path / "logs2", iters=1, extra=(f"resume={bad}",)), cuda=False
        )
        run_training(setup, log_dir=tmp_path / "run2")
        assert torch.all(seen["failed_count"] == 0)
        assert (
            "start-phase sampler state not restored (saved start-phase bins [99]" in capsys.readouterr().out
        )
    finally:
        HybridRunner.learn = orig_learn
