"""A tiny rsl-rl VecEnv (point masses pushed to the origin) to test the runner glue in isolation.

Not a stand-in for MimicEnv: it exists so that checkpoint / resume / SIGINT / DDP behaviour can
be checked in a second without physics (``support.PointEnv``; ``python tests/support.py LOG_DIR
ITERS`` trains on it, the SIGINT test runs that in a subprocess).
"""

from __future__ import annotations

from support import make_runner


def test_toy_env_learns(tmp_path):
    """Sanity of the harness: PPO via HybridRunner raises the toy env's return within 20 iterations."""
    r = make_runner(tmp_path, num_envs=8)
    r.learn(20)
    rew = [h["mean_reward"] for h in r.history]  # fixed 50-step episodes: first complete at it 4
    assert rew[-1] > rew[3] + 2.0, rew
