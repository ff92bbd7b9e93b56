"""Tasks ``T1-<Clip>-<Variant>`` (+ ``-Play``), registered in gymnasium's registry on import.

Every clip of the library gets the four variants BeyondMimic, Hybrid, Hybrid-FCS,
Hybrid-FCS-RTC (paper Sec. V (i)-(iv)) and their ``-Play`` twins (no randomisation, no early
termination, start at phase 0, 16 envs): the built-in clips (the paper's Walk, Sidestep,
Backstep, Kick, WalkToKneel, RunCircle, Jump, and ArmWave, the standing clip of the CPU training
profile), the retargeted mocap clips (``walk_cmu`` -> ``T1-WalkCMU-*``) and the clips of the
folders in ``$HYBRIDMIMIC_CLIPS`` (``os.pathsep``-separated; ``my_clip.npz`` -> ``T1-MyClip-*``).
Naming rules: :mod:`tasks.clips`. Motion sets (one policy on many clips,
:mod:`hybridmimic_rl.motion.motion_set`) are tasks too: the built-in sets of ``data/motion_sets``
(``T1-Paper7-*``: the paper's seven motions; ``T1-Locomotion-*``) and a set file of one's own
(:func:`register_motion_set`); any clip task also trains on a set with ``motion=<set>``.

Each id is a gymnasium spec (Isaac Lab's layout): ``entry_point`` :class:`tasks.gym_env.MimicGymEnv`,
``kwargs = {"env_cfg_entry_point": ..., "rsl_rl_cfg_entry_point": ...}``, no env checker, no
wrappers. ``gymnasium.make("T1-Walk-Hybrid", cfg=env_cfg, num_envs=2)`` returns the vectorised env.

* :func:`list_tasks` - every registered task id (a user's included once registered).
* :func:`get_cfgs` - fresh ``(MimicEnvCfg, RunnerCfg)`` through the spec's entry points; the
  agent config is the rsl-rl 5.5.1 runner config (Table IV) as a dataclass (``tasks.agents``;
  ``hybridmimic_rl.rl.config.runner_dict`` gives the dict).
* :func:`make` - ``gymnasium.make`` with overrides: ``motion=`` (clip name or file), top-level
  fields (``num_envs=1``, ``backend="mjc"``) or dotted paths (``**{"rewards.grf.weight": 0.2}``).
* :func:`register_task` (an env config of your own), :func:`register_clip`,
  :func:`register_clip_folder` (clips of your own), :func:`register_motion_set` (a set file);
  :func:`import_modules` imports a user's module (``train.py ext=``, ``play.py --import``).
"""

from __future__ import annotations

from .cfgs import PLAY_NUM_ENVS, TRAIN_NUM_ENVS, env_cfg_for, make_play
from .clips import CLIPS_ENV_VAR, TaskRegistrationError
from .ext import import_modules
from .gym_env import MimicGymEnv
from .registry import (
    AGENT_CFG_KEY,
    CLIPS,
    ENV_CFG_KEY,
    MOTIONS,
    SETS,
    VARIANTS,
    UnknownTaskError,
    apply_overrides,
    clip_task_ids,
    get_cfgs,
    list_tasks,
    load_cfg_from_registry,
    make,
    register_clip,
    register_clip_folder,
    register_library,
    register_motion_set,
    register_task,
    task_spec,
)

# isort: split
from .registry import register_library_at_import  # `python -m tasks`: a bad folder is one line

register_library_at_import()

__all__ = [
    "AGENT_CFG_KEY",
    "CLIPS",
    "CLIPS_ENV_VAR",
    "ENV_CFG_KEY",
    "MOTIONS",
    "PLAY_NUM_ENVS",
    "SETS",
    "TRAIN_NUM_ENVS",
    "VARIANTS",
    "MimicGymEnv",
    "TaskRegistrationError",
    "UnknownTaskError",
    "apply_overrides",
    "clip_task_ids",
    "env_cfg_for",
    "get_cfgs",
    "import_modules",
    "list_tasks",
    "load_cfg_from_registry",
    "make",
    "make_play",
    "register_clip",
    "register_clip_folder",
    "register_library",
    "register_motion_set",
    "register_task",
    "task_spec",
]
