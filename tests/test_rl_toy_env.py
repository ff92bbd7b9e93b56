"""A tiny rsl-rl VecEnv (point masses pushed to the origin) to test the runner glue in isolation.

Not a stand-in for MimicEnv: it exists so that checkpoint / resume / SIGINT / DDP behaviour can
be checked in a second without physics.  ``python tests/test_rl_toy_env.py LOG_DIR ITERS`` trains on it
(the SIGINT test runs that in a subprocess).
"""

from __future__ import annotations

import sys

import torch
from tensordict import TensorDict

from hybridmimic_rl.rl.overrides import to_plain
from tasks.agents import ActorCfg, CriticCfg, RunnerCfg


class PointEnv:
    num_actions = 2
    max_episode_length = 50

    def __init__(self, num_envs: int = 4, seed: int = 0, step_sleep: float = 0.0) -> None:
        self.num_envs = num_envs
        self.device = "cpu"
        self.cfg = {"name": "point", "num_envs": num_envs}
        self.gen = torch.Generator().manual_seed(seed)
        self.pos = torch.zeros(num_envs, 2)
        self.vel = torch.zeros(num_envs, 2)
        self.episode_length_buf = torch.zeros(num_envs, dtype=torch.long)
        self.step_sleep = step_sleep
        self._reset(torch.arange(num_envs))

    def _reset(self, ids: torch.Tensor) -> None:
        self.pos[ids] = torch.rand(len(ids), 2, generator=self.gen) * 2 - 1
        self.vel[ids] = 0.0
        self.episode_length_buf[ids] = 0

    def get_observations(self) -> TensorDict:
        return TensorDict(
            {"policy": torch.cat([self.pos, self.vel], -1), "critic": self.pos.norm(dim=-1, keepdim=True)},
            batch_size=[self.num_envs],
        )

    def step(self, actions: torch.Tensor):
        if self.step_sleep:
            import time

            time.sleep(self.step_sleep)
        self.vel = 0.1 * actions.clamp(-1, 1)
        self.pos = self.pos + self.vel
        dist = self.pos.norm(dim=-1)
        rew = -dist - 0.01 * actions.square().sum(-1)
        self.episode_length_buf += 1
        time_outs = self.episode_length_buf >= self.max_episode_length
        dones = time_outs.clone()
        extras = {"time_outs": time_outs, "log": {"/reward/dist": torch.exp(-4 * dist**2).mean()}}
        ids = dones.nonzero().flatten()
        if len(ids):
            self._reset(ids)
        return self.get_observations(), rew, dones.long(), extras


def toy_train_cfg(hidden=(16, 16), **alg) -> dict:
    cfg = RunnerCfg(
        num_steps_per_env=16,
        save_interval=1000,
        actor=ActorCfg(hidden_dims=hidden),
        critic=CriticCfg(hidden_dims=hidden),
    )
    cfg.algorithm.num_mini_batches = 2
    cfg.algorithm.num_learning_epochs = 2
    for k, v in alg.items():
        setattr(cfg.algorithm, k, v)
    d = to_plain(cfg)
    return d


def make_runner(log_dir, num_envs=4, seed=0, step_sleep=0.0, task_id="Toy-Point-Hybrid", variant="hybrid"):
    from hybridmimic_rl.rl.runner import HybridRunner

    torch.manual_seed(seed)
    env = PointEnv(num_envs, seed, step_sleep)
    return HybridRunner(
        env,
        toy_train_cfg(),
        str(log_dir) if log_dir else None,
        "cpu",
        task_id=task_id,
        variant=variant,
        env_cfg=env.cfg,
    )


def test_toy_env_learns(tmp_path):
    """Sanity of the harness: PPO via HybridRunner raises the toy env's return within 20 iterations."""
    r = make_runner(tmp_path, num_envs=8)
    r.learn(20)
    rew = [h["mean_reward"] for h in r.history]  # fixed 50-step episodes: first complete at it 4
    assert rew[-1] > rew[3] + 2.0, rew


if __name__ == "__main__":  # pragma: no cover
    r = make_runner(sys.argv[1], step_sleep=float(sys.argv[3]) if len(sys.argv) > 3 else 0.0)
    print("READY", flush=True)
    status = r.learn(int(sys.argv[2]))
    print(f"STATUS {status} {r.last_saved}", flush=True)
