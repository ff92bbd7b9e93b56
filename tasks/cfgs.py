"""Config entry points of the tasks (the values of a spec's ``env_cfg_entry_point`` and
``rsl_rl_cfg_entry_point``) and their resolution.

An entry point is either a callable returning a fresh config, a ``"module:attr"`` string naming
such a callable (a config class or a function: Isaac Lab's and mjlab's convention), or a config
instance (a dataclass; each resolution returns a deep copy). :func:`resolve_entry_point` turns
any of these into a fresh config.
"""

from __future__ import annotations

import copy
import dataclasses
import importlib
from dataclasses import dataclass
from typing import Any

from hybridmimic_rl.envs.config import MimicEnvCfg

from .agents import RunnerCfg
from .clips import TaskRegistrationError

TRAIN_NUM_ENVS = 8192  # Table IV
PLAY_NUM_ENVS = 16


def make_play(cfg: MimicEnvCfg) -> MimicEnvCfg:
    """Turn a training env config into its ``-Play`` twin (in place): 16 envs, no randomisation,
    no observation noise, no early termination, no adaptive sampling, start at phase 0."""
    cfg.num_envs = PLAY_NUM_ENVS
    cfg.events.enabled = False
    cfg.observations.noise = False
    cfg.terminations.enabled = False
    cfg.command.adaptive = False
    cfg.command.fixed_start_phase = 0.0
    return cfg


def env_cfg_for(motion: str, variant: str, play: bool = False) -> MimicEnvCfg:
    """The env config of a clip task: ``motion`` (library name or clip file) with ``variant``."""
    cfg = MimicEnvCfg(num_envs=TRAIN_NUM_ENVS, variant=variant)
    cfg.command.motion = motion
    return make_play(cfg) if play else cfg


@dataclass(frozen=True)
class ClipEnvCfg:
    """Env config entry point of a clip task: ``ClipEnvCfg("walk", "hybrid")()`` is a fresh
    ``MimicEnvCfg`` of ``T1-Walk-Hybrid``."""

    motion: str
    variant: str
    play: bool = False

    def __call__(self) -> MimicEnvCfg:
        return env_cfg_for(self.motion, self.variant, self.play)


@dataclass(frozen=True)
class PlayEnvCfg:
    """Env config entry point of a ``-Play`` twin: the training task's entry point, then
    :func:`make_play`."""

    train_entry_point: Any

    def __call__(self) -> MimicEnvCfg:
        cfg = resolve_entry_point(self.train_entry_point, "env_cfg_entry_point")
        if not isinstance(cfg, MimicEnvCfg):
            raise TaskRegistrationError(
                f"env_cfg_entry_point {self.train_entry_point!r} gave a {type(cfg).__name__}, "
                "not a MimicEnvCfg"
            )
        return make_play(cfg)


@dataclass(frozen=True)
class RunnerCfgEntry:
    """rsl-rl runner config entry point (Table IV) with the task's experiment name."""

    experiment_name: str

    def __call__(self) -> RunnerCfg:
        return RunnerCfg(experiment_name=self.experiment_name)


def load_attr(text: str, key: str) -> Any:
    """The object named by a ``"package.module:attr"`` string (``attr`` may be dotted)."""
    module, sep, attr = text.partition(":")
    if not sep or not module or not attr:
        raise TaskRegistrationError(f"{key} {text!r} is not of the form 'package.module:attr'")
    try:
        obj: Any = importlib.import_module(module)
    except ImportError as e:
        raise TaskRegistrationError(f"{key} {text!r}: cannot import {module!r}: {e}") from e
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise TaskRegistrationError(f"{key} {text!r}: {module!r} has no attribute {attr!r}")
        obj = getattr(obj, part)
    return obj


def resolve_entry_point(entry_point: Any, key: str) -> Any:
    """A fresh config from an entry point (callable, ``"module:attr"`` string or dataclass
    instance); ``key`` names the entry point in errors."""
    obj = load_attr(entry_point, key) if isinstance(entry_point, str) else entry_point
    if callable(obj):  # a config class, a function, or ClipEnvCfg / PlayEnvCfg / RunnerCfgEntry
        return obj()
    if dataclasses.is_dataclass(obj) or isinstance(obj, dict):
        return copy.deepcopy(obj)
    raise TaskRegistrationError(
        f"{key} {entry_point!r} is neither a callable, a 'module:attr' string nor a config instance"
    )
