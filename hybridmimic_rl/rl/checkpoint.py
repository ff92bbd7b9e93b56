"""Checkpoints: atomic writes, ``weights_only=True`` loading, and validation of their metadata.

A checkpoint is a dict of tensors and plain values only (it loads with ``torch.load(...,
weights_only=True)``)::

    actor_state_dict, critic_state_dict, optimizer_state_dict   # rsl-rl PPO.save()
    iter            # number of completed iterations (= index of the next one)
    infos = {format, task_id, variant, env_cfg (JSON dict), agent_cfg (JSON dict),
             tot_timesteps, tot_time}

Configs are stored as JSON-able dicts (never pickled objects).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import torch

CKPT_FORMAT = "hybridmimic-ckpt-1"
_REQUIRED = ("actor_state_dict", "critic_state_dict", "optimizer_state_dict", "iter", "infos")
_REQUIRED_INFOS = ("format", "task_id", "variant", "env_cfg", "agent_cfg")


class CheckpointError(RuntimeError):
    """A checkpoint file is missing, unreadable, incomplete, or belongs to another task/variant."""


def atomic_torch_save(obj: Any, path: str | Path) -> Path:
    """``torch.save`` to ``path.tmp`` in the same folder, fsync, then ``os.replace`` onto ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "wb") as f:
            torch.save(obj, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def make_infos(task_id: str, variant: str, env_cfg: dict, agent_cfg: dict, **extra: Any) -> dict:
    return {
        "format": CKPT_FORMAT,
        "task_id": task_id,
        "variant": variant,
        "env_cfg": env_cfg,
        "agent_cfg": agent_cfg,
        **extra,
    }


def load_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> dict:
    """Load and validate a checkpoint (``weights_only=True``); errors name the file and the problem."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint not found: {path}")
    try:
        ckpt = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as e:  # truncated / corrupt / not a torch file / pickled objects
        raise CheckpointError(f"checkpoint {path} cannot be read (corrupt or not a checkpoint): {e}") from e
    if not isinstance(ckpt, dict):
        raise CheckpointError(f"checkpoint {path} is a {type(ckpt).__name__}, not a dict")
    missing = [k for k in _REQUIRED if k not in ckpt]
    if missing:
        raise CheckpointError(f"checkpoint {path} lacks {missing} (not a hybridmimic-rl training checkpoint)")
    infos = ckpt["infos"]
    if not isinstance(infos, dict) or any(k not in infos for k in _REQUIRED_INFOS):
        raise CheckpointError(f"checkpoint {path}: 'infos' must hold {list(_REQUIRED_INFOS)}")
    if infos["format"] != CKPT_FORMAT:
        raise CheckpointError(f"checkpoint {path}: format {infos['format']!r}, expected {CKPT_FORMAT!r}")
    return ckpt


def check_compatible(ckpt: dict, task_id: str, variant: str, path: str | Path = "<checkpoint>") -> None:
    """Raise if a checkpoint was trained on another task or controller variant."""
    infos = ckpt["infos"]
    if infos["variant"] != variant:
        raise CheckpointError(
            f"checkpoint {path} is for variant {infos['variant']!r} (task {infos['task_id']!r}), "
            f"cannot resume/play task {task_id!r} of variant {variant!r}: action spaces differ"
        )
    if base_task(infos["task_id"]) != base_task(task_id):
        raise CheckpointError(
            f"checkpoint {path} was trained on task {infos['task_id']!r}, not {task_id!r} "
            "(pass the matching task, or --task to override for play)"
        )


def base_task(task_id: str) -> str:
    """Task id without the ``-Play`` suffix (a Play twin shares its training task's checkpoints)."""
    return task_id[: -len("-Play")] if task_id.endswith("-Play") else task_id


def variant_of(task_id: str) -> str:
    """``T1-Kick-Hybrid(-Play)`` → ``Hybrid``: the last dash-separated part of the base id."""
    return base_task(task_id).rsplit("-", 1)[-1]
