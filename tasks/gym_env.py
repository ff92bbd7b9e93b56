"""The gymnasium entry point of every task: :class:`MimicGymEnv`, a ``MimicEnv`` that is also a
``gymnasium.Env`` (as Isaac Lab's ``ManagerBasedRLEnv`` and mjlab's ``ManagerBasedRlEnv`` are).

``gymnasium.make`` refuses an env that is not a ``gymnasium.Env``, so the entry point cannot be
``MimicEnv`` itself. The tasks are registered with ``disable_env_checker=True``,
``order_enforce=False`` and no ``max_episode_steps``, so ``gymnasium.make(task_id, cfg=...)``
returns this env *unwrapped*: it is an rsl-rl ``VecEnv`` (``get_observations()``, a 4-tuple
``step`` on torch tensors, each env reset by the env itself when done) that ``OnPolicyRunner`` takes
as it is. gymnasium's ``PassiveEnvChecker`` checks the single-env numpy API (``reset``, a 5-tuple
``step``), which a batched torch env does not have, so leave it off (Isaac Lab and mjlab do).
"""

from __future__ import annotations

import copy
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from hybridmimic_rl.envs.config import MimicEnvCfg
from hybridmimic_rl.envs.mimic_env import MimicEnv

from .cfgs import resolve_entry_point
from .registry import ENTRY_POINT as ENTRY_POINT  # the string gymnasium resolves to MimicGymEnv
from .registry import apply_overrides


class MimicGymEnv(MimicEnv, gym.Env):
    """``gymnasium.make(task_id, cfg=env_cfg, **overrides)`` builds this.

    * ``cfg``: the env config (default: a fresh one from the spec's ``env_cfg_entry_point``),
    * ``clip``: a ``MotionClip`` object instead of ``cfg.command.motion``'s file,
    * ``overrides``: config fields applied on top (``num_envs=2``, ``backend="mjc"``,
      ``motion="walk_cmu"`` for ``command.motion``, dotted paths ``**{"rewards.grf.weight": 0.2}``);
      with overrides the env gets a deep copy of ``cfg`` (the caller's object stays as it was),
      without them ``cfg`` itself, as ``MimicEnv(cfg)``.

    ``env_cfg_entry_point`` / ``rsl_rl_cfg_entry_point`` arrive from the spec's kwargs (gymnasium
    passes every spec kwarg to the entry point); the agent config is not the env's business.
    Spaces (Isaac Lab's names): ``single_action_space`` / ``single_observation_space`` of one env,
    ``action_space`` / ``observation_space`` batched over ``num_envs``.
    """

    is_vector_env = True
    metadata: dict[str, Any] = {"render_modes": [], "torch": True, "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(
        self,
        cfg: MimicEnvCfg | None = None,
        clip: Any = None,
        render_mode: str | None = None,
        env_cfg_entry_point: Any = None,
        rsl_rl_cfg_entry_point: Any = None,
        **overrides: Any,
    ) -> None:
        if render_mode is not None:
            raise ValueError(
                f"render_mode={render_mode!r}: the T1 tasks do not render through gymnasium; "
                "play.py records rerun recordings"
            )
        if cfg is None:
            if env_cfg_entry_point is None:
                raise ValueError("MimicGymEnv needs cfg= or an env_cfg_entry_point (from the spec)")
            cfg = resolve_entry_point(env_cfg_entry_point, "env_cfg_entry_point")
        elif overrides:
            cfg = copy.deepcopy(cfg)
        if not isinstance(cfg, MimicEnvCfg):
            raise TypeError(f"cfg must be a MimicEnvCfg, got {type(cfg).__name__}")
        if overrides:
            apply_overrides(cfg, **overrides)
        self.render_mode = None
        MimicEnv.__init__(self, cfg, clip=clip)
        bound = float(cfg.actions.clip)  # the env clips raw actions to +-clip
        self.single_action_space = gym.spaces.Box(-bound, bound, (self.num_actions,), np.float32)
        obs = self.get_observations()
        self.single_observation_space = gym.spaces.Dict(
            {k: gym.spaces.Box(-np.inf, np.inf, tuple(v.shape[1:]), np.float32) for k, v in obs.items()}
        )
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Not available: each env resets itself when it is done (rsl-rl ``VecEnv``); the current
        observations are ``get_observations()`` and ``cfg.seed`` seeds the env at construction."""
        raise NotImplementedError(
            "MimicEnv has no reset(): each env resets itself when done (rsl-rl VecEnv); read "
            "get_observations(), set the seed with cfg.seed"
        )
