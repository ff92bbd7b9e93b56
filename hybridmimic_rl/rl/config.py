"""The rsl-rl 5.5.1 ``train_cfg`` dict of an agent config (the dataclasses of ``tasks.agents``,
Table IV defaults, or a dict of the same shape)."""

from __future__ import annotations

import copy
import dataclasses
from typing import Any

from hybridmimic_rl.rl.overrides import to_plain


def runner_dict(agent_cfg: Any) -> dict:
    """The rsl-rl ``train_cfg`` dict for an agent config (dataclass or dict); a deep copy."""
    if dataclasses.is_dataclass(agent_cfg) or isinstance(agent_cfg, dict):
        d = to_plain(copy.deepcopy(agent_cfg))
    else:
        raise TypeError(f"agent config must be a dataclass or dict, got {type(agent_cfg).__name__}")
    for key in ("num_steps_per_env", "algorithm", "actor", "critic", "obs_groups"):
        if key not in d:
            raise ValueError(f"agent config has no {key!r} entry (keys: {sorted(d)})")
    for sect in ("actor", "critic"):  # rsl-rl wants sequences, JSON gives lists: fine for MLP
        d[sect]["hidden_dims"] = list(d[sect]["hidden_dims"])
    d.setdefault("save_interval", 500)
    return d
