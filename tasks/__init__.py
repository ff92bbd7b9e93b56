"""Task registry: ``T1-<Motion>-<Variant>`` (+ ``-Play``) -> (env config, agent config).

Motions: the built-in clips (the paper's Walk, Sidestep, Backstep, Kick, WalkToKneel, RunCircle,
Jump, and ArmWave, the standing clip of the CPU training profile);
variants: BeyondMimic, Hybrid, Hybrid-FCS, Hybrid-FCS-RTC (paper Sec. V (i)-(iv)). ``-Play``
twins disable every randomisation and early termination and start at phase 0.

* :func:`list_tasks` - all 64 ids.
* :func:`get_cfgs` - ``(MimicEnvCfg, RunnerCfg)``; the agent config is the rsl-rl 5.5.1 runner
  config (Table IV) as a dataclass (``tasks.agents``; ``hybridmimic_rl.rl.config.runner_dict``
  gives the dict).
* :func:`make` - ``MimicEnv`` with overrides: ``motion=PATH`` (any clip file), top-level fields
  (``num_envs=1``, ``backend="mjc"``) or dotted paths (``**{"rewards.grf.weight": 0.2}``).
"""

from __future__ import annotations

from .registry import MOTIONS, VARIANTS, UnknownTaskError, apply_overrides, get_cfgs, list_tasks, make

__all__ = ["MOTIONS", "VARIANTS", "UnknownTaskError", "apply_overrides", "get_cfgs", "list_tasks", "make"]
