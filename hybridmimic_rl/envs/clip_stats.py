"""Per-clip training statistics of a motion-set env (sets of two or more clips; issue 25).

Every env step adds, per clip ``c`` (over the envs tracking it during the step): the env steps,
the sum of the step's tracking reward (the six BeyondMimic tracking terms, as the progress line's
``tracking``), the early terminations (falls: dones that are not time-outs), the episodes that
ended and their lengths. This is one fixed-shape device vector (:meth:`ClipStats.step_vector`, a
one-hot ``(C, N)`` matrix times an ``(N, 5)`` stack: no host read, so it runs inside the captured
step), appended to the env's episode statistics and copied to the host with them, once per step
(``MimicEnv._episode_log``). :meth:`ClipStats.accumulate` adds it up on the host;
:meth:`ClipStats.summary` gives the rates since the last summary (the training runner takes one
per iteration: :mod:`hybridmimic_rl.rl.clip_log`) together with the adaptive sampler's current
per-clip start probability and failure count.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from .config import TRACKING_TERMS

FIELDS = ("env_steps", "tracking", "falls", "episodes", "episode_steps")


class ClipStats:
    """Per-clip sums of a set's env steps (see the module docstring); ``names`` the set's clips."""

    def __init__(
        self, names: Sequence[str], reward_names: Sequence[str], device: torch.device, dt: float
    ) -> None:
        self.names, self.dt = tuple(names), float(dt)
        C = len(self.names)
        self._arange = torch.arange(C, device=device)[:, None]
        rows = [list(reward_names).index(k) for k in TRACKING_TERMS if k in reward_names]
        self._track_rows = torch.tensor(rows, dtype=torch.long, device=device)
        self.size = (len(FIELDS) + 2) * C
        self._sums = np.zeros((C, len(FIELDS)))
        self._prob = np.full(C, np.nan)
        self._fail = np.full(C, np.nan)

    def step_vector(self, env, dones: torch.Tensor, time_outs: torch.Tensor, values: torch.Tensor):
        """``(7 C,)``: per clip the five :data:`FIELDS` of this step (clip-major), then the sampler's
        start probability and EMA failure count of each clip. ``values (K, N)``: the step's reward
        terms (rows in ``env.reward_names`` order); ``episode_length_buf`` is read before resets."""
        onehot = (env.clip_idx[None] == self._arange).float()  # (C, N)
        d = dones.float()
        X = torch.stack(
            [torch.ones_like(d), values[self._track_rows].sum(0), (dones & ~time_outs).float(), d,
             env.episode_length_buf.float() * d], dim=1,
        )  # fmt: skip
        per = onehot @ X  # (C, 5)
        s = env.sampler
        return torch.cat([per.flatten(), s.clip_probabilities(), s.clip_failures()])

    def accumulate(self, values: Sequence[float]) -> None:
        """Add one step's :meth:`step_vector` (host copy)."""
        C, F = len(self.names), len(FIELDS)
        v = np.asarray(values, dtype=np.float64)
        if v.shape != (self.size,):
            raise ValueError(f"ClipStats.accumulate: expected {self.size} values, got {v.shape}")
        self._sums += v[: C * F].reshape(C, F)
        self._prob, self._fail = v[C * F : C * F + C], v[C * F + C :]

    def summary(self, reset: bool = True) -> list[dict]:
        """One row per clip since the last reset: ``env_steps``, ``falls_per_1k`` (early terminations
        per 1000 env steps on the clip), ``tracking_per_step``, ``episodes`` (ended),
        ``mean_episode_s`` (of those; None if none ended), ``sampling_prob``, ``failure_ema``."""
        rows = []
        for i, name in enumerate(self.names):
            steps, track, falls, eps, ep_steps = self._sums[i]
            rows.append({
                "clip": name,
                "env_steps": int(steps),
                "falls_per_1k": float(falls / steps * 1000.0) if steps else None,
                "tracking_per_step": float(track / steps) if steps else None,
                "episodes": int(eps),
                "mean_episode_s": float(ep_steps / eps * self.dt) if eps else None,
                "sampling_prob": float(self._prob[i]),
                "failure_ema": float(self._fail[i]),
            })  # fmt: skip
        if reset:
            self._sums[:] = 0.0
        return rows


def clip_stats_for(env) -> ClipStats | None:
    """The env's :class:`ClipStats` when it tracks a set of two or more clips, else None (set
    after ``env.motion``, ``env.reward_names`` and ``env.dt``)."""
    if env.motion.num_clips < 2:
        return None
    return ClipStats(env.clip_names, env.reward_names, env.device, env.dt)
