"""The registry behind :mod:`tasks` (see its docstring): the tasks live in gymnasium's registry.

It stands alone: the entry point :class:`tasks.gym_env.MimicGymEnv` is named by its import path
(:data:`ENTRY_POINT`, resolved by gymnasium when a task is made), and ``tasks.gym_env`` imports
this module (for :func:`apply_overrides`), never the reverse.

A task is a gymnasium spec whose kwargs hold an ``env_cfg_entry_point`` and an
``rsl_rl_cfg_entry_point`` (Isaac Lab's contract); :func:`list_tasks` lists exactly those, in the
order they were registered, so a task that a user's package registers with ``gymnasium.register``
or :func:`register_task` is a task like the built-in ones.
"""

from __future__ import annotations

import dataclasses
import difflib
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym

from hybridmimic_rl.envs.config import MimicEnvCfg
from hybridmimic_rl.envs.variants import VARIANTS as ALL_VARIANTS

from .cfgs import ClipEnvCfg, PlayEnvCfg, RunnerCfgEntry, resolve_entry_point
from .clips import (
    CLIPS_ENV_VAR,
    ClipSource,
    TaskRegistrationError,
    env_var_folders,
    file_source,
    folder_sources,
    library_sources,
    set_file_source,
    set_sources,
)

ENTRY_POINT = "tasks.gym_env:MimicGymEnv"  # every task's gymnasium entry point (a string: no import)
ENV_CFG_KEY = "env_cfg_entry_point"
AGENT_CFG_KEY = "rsl_rl_cfg_entry_point"
PLAY = "-Play"
VARIANTS: dict[str, str] = {v.task_suffix: v.name for v in ALL_VARIANTS.values()}  # task suffix -> name
CLIPS: dict[str, ClipSource] = {}  # clip name (the id's middle part) -> its source, as registered
MOTIONS: dict[str, str] = {}  # clip name -> env.command.motion ("walk", "walk_cmu", a file path)
SETS: dict[str, ClipSource] = {}  # motion-set name -> its source (also in CLIPS / MOTIONS: "paper7", a file)
_IMPORT_HINT = (
    "a task of your own package needs its module imported first: train.py ext=MODULE, play.py --import MODULE"
)


class UnknownTaskError(KeyError):
    """An unknown task id; the message lists close matches."""

    def __str__(self) -> str:
        return str(self.args[0])


def _is_task(spec: Any) -> bool:
    kwargs = getattr(spec, "kwargs", None) or {}
    return ENV_CFG_KEY in kwargs and AGENT_CFG_KEY in kwargs


def list_tasks() -> list[str]:
    """Every registered task id (the gymnasium specs with both config entry points)."""
    return [task_id for task_id, spec in gym.registry.items() if _is_task(spec)]


def task_spec(task_id: str) -> gym.envs.registration.EnvSpec:
    """The gymnasium spec of a task; :class:`UnknownTaskError` (close matches) if there is none."""
    spec = gym.registry.get(task_id) if isinstance(task_id, str) else None
    if spec is None or not _is_task(spec):
        ids = list_tasks()
        close = difflib.get_close_matches(str(task_id), ids, n=5, cutoff=0.5)
        hint = f"; did you mean {', '.join(close)}?" if close else ""
        raise UnknownTaskError(
            f"unknown task {task_id!r}{hint} (`python -m tasks` lists all {len(ids)}; {_IMPORT_HINT})"
        )
    return spec


def load_cfg_from_registry(task_id: str, entry_point_key: str) -> Any:
    """A fresh config from the task's ``entry_point_key`` (Isaac Lab's function of that name)."""
    spec = task_spec(task_id)
    return resolve_entry_point(spec.kwargs[entry_point_key], f"task {task_id!r}: {entry_point_key}")


def get_cfgs(task_id: str) -> tuple[MimicEnvCfg, Any]:
    """Fresh ``(env_cfg, agent_cfg)`` of a task through its spec's entry points."""
    env_cfg = load_cfg_from_registry(task_id, ENV_CFG_KEY)
    if not isinstance(env_cfg, MimicEnvCfg):
        raise TaskRegistrationError(
            f"task {task_id!r}: {ENV_CFG_KEY} gave a {type(env_cfg).__name__}, not a MimicEnvCfg"
        )
    return env_cfg, load_cfg_from_registry(task_id, AGENT_CFG_KEY)


def _gym_register(task_id: str, env_ep: Any, agent_ep: Any, entry_point: Any) -> None:
    try:
        gym.register(
            id=task_id,
            entry_point=entry_point,
            disable_env_checker=True,
            order_enforce=False,
            kwargs={ENV_CFG_KEY: env_ep, AGENT_CFG_KEY: agent_ep},
        )
    except gym.error.Error as e:
        raise TaskRegistrationError(f"task id {task_id!r}: {e}") from None


def _check_new_ids(ids: list[str], what: str) -> None:
    for task_id in ids:
        if task_id in gym.registry:
            raise TaskRegistrationError(
                f"{what}: task id {task_id!r} is already registered ({_origin(gym.registry[task_id])}); "
                "pick another id or name"
            )


def _origin(spec: Any) -> str:
    kwargs = getattr(spec, "kwargs", None) or {}
    if ENV_CFG_KEY in kwargs:
        return f"{ENV_CFG_KEY}={kwargs[ENV_CFG_KEY]!r}"
    return f"entry_point={spec.entry_point!r}"


def register_task(
    task_id: str,
    env_cfg_entry_point: Any,
    rsl_rl_cfg_entry_point: Any = None,
    play: bool = True,
    entry_point: Any = ENTRY_POINT,
) -> list[str]:
    """Register ``task_id`` (and, with ``play``, its ``-Play`` twin: the same env config through
    :func:`tasks.cfgs.make_play`) in gymnasium's registry; returns the ids.

    ``env_cfg_entry_point``: a callable / ``"module:attr"`` / config instance giving the
    ``MimicEnvCfg``; ``rsl_rl_cfg_entry_point``: the same for the runner config (default: Table IV,
    ``experiment_name=task_id``). An id that is already registered is a :class:`TaskRegistrationError`.
    """
    if not isinstance(task_id, str) or not task_id:
        raise TaskRegistrationError(f"task id must be a non-empty string, got {task_id!r}")
    if play and task_id.endswith(PLAY):
        raise TaskRegistrationError(f"task id {task_id!r} ends in {PLAY!r}: register the training id")
    if env_cfg_entry_point is None:
        raise TaskRegistrationError(f"task {task_id!r}: {ENV_CFG_KEY} is required")
    ids = [task_id] + ([task_id + PLAY] if play else [])
    _check_new_ids(ids, f"register_task({task_id!r})")
    agent_ep = RunnerCfgEntry(task_id) if rsl_rl_cfg_entry_point is None else rsl_rl_cfg_entry_point
    _gym_register(task_id, env_cfg_entry_point, agent_ep, entry_point)
    if play:
        _gym_register(task_id + PLAY, PlayEnvCfg(env_cfg_entry_point), agent_ep, entry_point)
    return ids


def clip_task_ids(name: str) -> list[str]:
    """The eight ids of a clip name: the four variants, then their ``-Play`` twins."""
    base = [f"T1-{name}-{suffix}" for suffix in VARIANTS]
    return base + [b + PLAY for b in base]


def _add_clips(sources: list[ClipSource]) -> list[str]:
    """Register the clips' tasks; every collision is checked before anything is registered. A clip
    registered again (same name, same clip) is a no-op (its ids are still returned)."""
    known = {name.lower(): src for name, src in CLIPS.items()}
    new: list[ClipSource] = []
    ids: list[str] = []
    for src in sources:
        prev = known.get(src.name.lower())
        if prev is not None and prev != src:
            raise TaskRegistrationError(
                f"clip name collision: {src.origin} would be {src.name!r}, the name of {prev.origin} "
                f"(tasks T1-{prev.name}-*); rename one of the files"
            )
        if prev is None:
            _check_new_ids(clip_task_ids(src.name), src.origin)
            known[src.name.lower()] = src
            new.append(src)
        ids += clip_task_ids(src.name)
    for src in new:
        CLIPS[src.name] = src
        MOTIONS[src.name] = src.motion
        for play in (False, True):
            for suffix, variant in VARIANTS.items():
                base = f"T1-{src.name}-{suffix}"
                env_ep = ClipEnvCfg(src.motion, variant, play)
                _gym_register(base + (PLAY if play else ""), env_ep, RunnerCfgEntry(base), ENTRY_POINT)
    return ids


def register_clip(path: str | Path, name: str | None = None) -> list[str]:
    """The four variants (+ ``-Play``) of one clip file, named ``name`` or CamelCase of its stem."""
    return _add_clips([file_source(path, name)])


def register_clip_folder(path: str | Path) -> list[str]:
    """The tasks of every clip file in a folder (``tasks.clips.CLIP_SUFFIXES``, not recursive),
    each named CamelCase of its stem; returns the ids. Collisions with any registered clip name
    (case-insensitive) or task id raise :class:`TaskRegistrationError` before anything is added."""
    return _add_clips(folder_sources(path))


def register_motion_set(path: str | Path, name: str | None = None) -> list[str]:
    """The four variants (+ ``-Play``) of a motion-set file (YAML / JSON,
    ``hybridmimic_rl.motion.motion_set``), named ``name``, its ``name`` key or its stem."""
    src = set_file_source(path, name)
    ids = _add_clips([src])
    SETS[src.name] = CLIPS[src.name]
    return ids


def register_library() -> list[str]:
    """The built-in and mocap clips' tasks, the built-in motion sets' (``data/motion_sets``), then
    those of ``$HYBRIDMIMIC_CLIPS``'s folders (``import tasks`` runs this)."""
    ids = _add_clips(library_sources())
    sets = set_sources()
    ids += _add_clips(sets)
    SETS.update({s.name: s for s in sets})
    for folder in env_var_folders():
        try:
            ids += _add_clips(folder_sources(folder))
        except TaskRegistrationError as e:
            raise TaskRegistrationError(f"${CLIPS_ENV_VAR}: {e}") from None
    return ids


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


def make(task_id: str, clip: Any = None, **env_overrides: Any) -> Any:
    """``gymnasium.make(task_id, clip=clip, **env_overrides)`` for a task id (a clear
    :class:`UnknownTaskError` for an unknown one): the ``MimicGymEnv`` of the task with overrides
    (``motion=`` a clip name or file, ``num_envs=1``, ``backend="mjc"``, dotted field paths)."""
    task_spec(task_id)
    return gym.make(task_id, clip=clip, **env_overrides)


def register_library_at_import() -> list[str]:
    """What ``import tasks`` runs: :func:`register_library`. ``python -m tasks`` imports this
    package before ``tasks/__main__.py`` runs (Python sets ``sys.argv[0]`` to ``"-m"`` while it
    locates the module): a registration error there (a bad ``$HYBRIDMIMIC_CLIPS`` folder) is one
    line on stderr and exit code 2, as every other error of that command; any other import raises."""
    try:
        return register_library()
    except TaskRegistrationError as e:
        if sys.argv[:1] != ["-m"]:
            raise
        print(f"python -m tasks: error: {e}", file=sys.stderr)
        raise SystemExit(2) from None

