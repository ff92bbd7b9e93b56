"""The registry behind :mod:`tasks` (see its docstring)."""

from __future__ import annotations

import dataclasses
import difflib
from typing import Any

from hybridmimic_rl.envs.config import MimicEnvCfg
from hybridmimic_rl.envs.variants import VARIANTS as ALL_VARIANTS

MOTIONS: dict[str, str] = {
    "Walk": "walk",
    "Sidestep": "sidestep",
    "Backstep": "backstep",
    "Kick": "kick",
    "WalkToKneel": "walk_to_kneel",
    "RunCircle": "run_circle",
    "Jump": "jump",
    "ArmWave": "arm_wave",  # not from the paper: the CPU training profile's clip
}
VARIANTS: dict[str, str] = {v.task_suffix: v.name for v in ALL_VARIANTS.values()}  # task suffix -> name
PLAY = "-Play"


class UnknownTaskError(KeyError):
    """An unknown task id; the message lists close matches."""

    def __str__(self) -> str:
        return str(self.args[0])


TRAIN_NUM_ENVS = 8192  # Table IV
PLAY_NUM_ENVS = 16


def _ids() -> tuple[str, ...]:
    base = [f"T1-{m}-{v}" for m in MOTIONS for v in VARIANTS]
    return tuple(base + [b + PLAY for b in base])


_TASK_IDS = _ids()


def list_tasks() -> list[str]:
    return list(_TASK_IDS)


def _parse(task_id: str) -> tuple[str, str, bool]:
    if not isinstance(task_id, str) or task_id not in _TASK_IDS:
        close = difflib.get_close_matches(str(task_id), _TASK_IDS, n=5, cutoff=0.5)
        hint = f"; did you mean {', '.join(close)}?" if close else ""
        raise UnknownTaskError(
            f"unknown task id {task_id!r}{hint} (`python -m tasks` lists all {len(_TASK_IDS)})"
        )
    play = task_id.endswith(PLAY)
    core = task_id[: -len(PLAY)] if play else task_id
    _, motion, variant = core.split("-", 2)
    return MOTIONS[motion], VARIANTS[variant], play


def env_cfg_for(motion: str, variant: str, play: bool) -> MimicEnvCfg:
    cfg = MimicEnvCfg(num_envs=PLAY_NUM_ENVS if play else TRAIN_NUM_ENVS, variant=variant)
    cfg.command.motion = motion
    if play:
        cfg.events.enabled = False
        cfg.observations.noise = False
        cfg.terminations.enabled = False
        cfg.command.adaptive = False
        cfg.command.fixed_start_phase = 0.0
    return cfg


def agent_cfg_for(task_id: str):
    """Table IV PPO / runner config (rsl-rl 5.5.1 ``train_cfg`` shape, as a dataclass)."""
    from .agents import RunnerCfg

    core = task_id[: -len(PLAY)] if task_id.endswith(PLAY) else task_id
    return RunnerCfg(experiment_name=core)


def get_cfgs(task_id: str) -> tuple[MimicEnvCfg, Any]:
    """Fresh ``(env_cfg, agent_cfg)`` for a task id (KeyError with close matches when unknown)."""
    motion, variant, play = _parse(task_id)
    return env_cfg_for(motion, variant, play), agent_cfg_for(task_id)


def _set_path(cfg: Any, path: str, value: Any) -> None:
    parts = path.split(".")
    obj = cfg
    for i, p in enumerate(parts):
        if not dataclasses.is_dataclass(obj) or p not in {f.name for f in dataclasses.fields(obj)}:
            known = [f.name for f in dataclasses.fields(obj)] if dataclasses.is_dataclass(obj) else []
            raise KeyError(f"unknown env config field {'.'.join(parts[: i + 1])!r}; known here: {known}")
        if i == len(parts) - 1:
            setattr(obj, p, value)
        else:
            obj = getattr(obj, p)


def apply_overrides(cfg: MimicEnvCfg, **overrides: Any) -> MimicEnvCfg:
    """``motion=`` sets ``command.motion``; other keys are (dotted) config field paths."""
    for key, value in overrides.items():
        _set_path(cfg, "command.motion" if key == "motion" else key, value)
    cfg.validate()
    return cfg


def make(task_id: str, clip=None, **env_overrides: Any):
    """Build the ``MimicEnv`` of a task (``clip``: a MotionClip object instead of a file)."""
    from hybridmimic_rl.envs.mimic_env import MimicEnv

    env_cfg, _ = get_cfgs(task_id)
    apply_overrides(env_cfg, **env_overrides)
    return MimicEnv(env_cfg, clip=clip)
