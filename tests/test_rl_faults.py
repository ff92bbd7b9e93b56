"""Training under faults (issue 20): a NaN world mid-rollout, a SIGKILLed train.py, run naming.

* A world whose simulator state turns NaN is reset by the env's physics-failure term: training goes
  on, nothing non-finite reaches the PPO update, and the failure is counted per iteration
  (history, progress line, ``Train/physics_failures`` in TensorBoard).
* ``train.py`` killed with SIGKILL (no handler runs) after a periodic save: every checkpoint on
  disk is complete and ``resume=`` continues from the last one at the next iteration.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from rsl_rl.algorithms import PPO
from support import TASK, tiny_args
from tensordict import TensorDict

from hybridmimic_rl.rl import train_cli
from hybridmimic_rl.rl.checkpoint import load_checkpoint
from hybridmimic_rl.rl.train_cli import build_setup, make_log_dir, run_training

ROOT = Path(__file__).resolve().parents[1]
POISON_STEP = 5  # the 5th env step of the first rollout (8 steps per iteration)
STATE = ("qpos", "qvel", "body_pos_w", "body_quat_w", "body_lin_vel_w", "body_ang_vel_w", "com_pos",
         "com_vel", "base_ang_vel_w")  # fmt: skip


def poisoned_make_env(world: int):
    """``train_cli.make_env`` whose mjc backend turns ``world``'s whole state NaN after the
    ``POISON_STEP``-th policy step (the torch buffers and MuJoCo's own qpos / qvel)."""
    make = train_cli.make_env

    def build(env_cfg):
        env = make(env_cfg)
        sim, step, calls = env.sim, env.sim.step, [0]

        def step_then_poison(nsubsteps: int = 1) -> None:
            step(nsubsteps)
            calls[0] += 1
            if calls[0] == POISON_STEP:
                sim.datas[world].qpos[:] = np.nan
                sim.datas[world].qvel[:] = np.nan
                for name in STATE:
                    getattr(sim, name)[world] = float("nan")

        sim.step = step_then_poison
        return env

    return build


def finite(x: torch.Tensor | TensorDict) -> bool:
    """Every element of a tensor (or of every tensor of a TensorDict) is finite."""
    tensors = list(x.values()) if isinstance(x, TensorDict) else [x]
    return all(bool(torch.isfinite(t).all()) for t in tensors)


def test_nan_world_is_reset_counted_and_never_reaches_ppo(tmp_path, sway_clip_path, monkeypatch, capsys):
    checked: list[dict] = []
    update = PPO.update

    def checked_update(self: PPO) -> dict:
        st = self.storage
        parts = {"observations": st.observations, "rewards": st.rewards, "values": st.values,
                 "returns": st.returns, "advantages": st.advantages, "actions": st.actions,
                 "actions_log_prob": st.actions_log_prob}  # fmt: skip
        checked.append({k: finite(v) for k, v in parts.items()})
        losses = update(self)
        checked[-1]["losses"] = all(np.isfinite(v) for v in losses.values())
        return losses

    monkeypatch.setattr(PPO, "update", checked_update)
    monkeypatch.setattr(train_cli, "make_env", poisoned_make_env(world=1))
    setup = build_setup(tiny_args(sway_clip_path, tmp_path / "logs", iters=3), cuda=False)
    runner = run_training(setup, log_dir=tmp_path / "run")
    out = capsys.readouterr().out
    assert runner.status == "done" and runner.current_learning_iteration == 3
    assert len(checked) == 3 and all(all(c.values()) for c in checked), checked
    assert [h["physics_failures"] for h in runner.history] == [1, 0, 0]
    assert runner.env.physics_failures == 1  # the env's own counter agrees
    assert all(finite(p.detach()) for p in runner.alg.actor.parameters())
    lines = [line for line in out.splitlines() if line.startswith("[train] it ")]
    assert "physics failures 1" in lines[0] and "physics failures" not in lines[1] + lines[2], lines
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    ev = EventAccumulator(str(tmp_path / "run"))
    ev.Reload()
    assert [s.value for s in ev.Scalars("Train/physics_failures")] == [1.0, 0.0, 0.0]


def test_sigkill_after_a_periodic_save_then_resume_continues(tmp_path, sway_clip_path):
    """SIGKILL after ``model_2.pt``: every ``model_*.pt`` loads; resuming the last one (iteration
    N) runs iteration N + 1 and saves ``model_<N+1>.pt``."""
    logs = tmp_path / "logs"
    args = tiny_args(sway_clip_path, logs, iters=100000, extra=("save_interval=1", "run_name=killed"))
    proc = subprocess.Popen([sys.executable, str(ROOT / "train.py"), *args], cwd=ROOT, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)  # fmt: skip
    lines, t0 = [], time.time()
    while time.time() - t0 < 300:
        line = proc.stdout.readline()
        lines.append(line)
        if (line.startswith("[train] saved") and line.rstrip().endswith("model_2.pt")) or not line:
            break
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL, "".join(lines)
    (run_dir,) = logs.glob("*/*_killed")
    assert run_dir.parent.name == f"{TASK}+sway"  # named after the clip actually trained on
    ckpts = {load_checkpoint(p)["iter"]: p for p in run_dir.glob("model_*.pt")}  # all complete
    last = max(ckpts)
    assert last >= 2 and ckpts[last].name == f"model_{last}.pt", sorted(ckpts)
    resume = tiny_args(sway_clip_path, logs, iters=1, extra=(f"resume={ckpts[last]}", "run_name=resumed"))
    r = subprocess.run([sys.executable, str(ROOT / "train.py"), *resume], cwd=ROOT, text=True,
                       capture_output=True, timeout=300)  # fmt: skip
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"[train] resumed {ckpts[last]} at iteration {last}" in r.stdout, r.stdout
    assert f"[train] it {last + 1:>5}/{last + 1}" in r.stdout, r.stdout
    (resumed,) = logs.glob("*/*_resumed")
    assert load_checkpoint(resumed / f"model_{last + 1}.pt")["iter"] == last + 1


@pytest.mark.parametrize(
    ("args", "experiment"),
    [
        ([], "T1-ArmWave-BeyondMimic"),  # the default task with its own clip
        (["env.command.motion=arm_wave"], "T1-ArmWave-BeyondMimic"),  # named explicitly: the same clip
        (["env.command.motion={clip}"], "T1-ArmWave-BeyondMimic+sway"),  # a custom clip file: its stem
        (["env.command.motion=walk"], "T1-ArmWave-BeyondMimic+walk"),  # another library clip
        (["task=T1-Kick-Hybrid", "env.command.motion={clip}"], "T1-Kick-Hybrid+sway"),
        (["env.command.motion={clip}", "experiment_name=mine"], "mine"),  # the user's name wins
    ],
)
def test_runs_are_named_after_the_clip_used(args, experiment, sway_clip_path, tmp_path):
    setup = build_setup([a.format(clip=sway_clip_path) for a in args] + [f"log_root={tmp_path}"], cuda=False)
    assert setup.agent_cfg.experiment_name == experiment
    assert make_log_dir(setup).parent == tmp_path / experiment
