"""Checks of a command line's inputs before anything is built or written (issue 20).

``train.py``, ``play.py`` and ``export.py`` run these first; each bad input is an
:class:`InputError` (or a :class:`~hybridmimic_rl.rl.checkpoint.CheckpointError`) whose message is
one line naming the option and the problem, which the command prints on stderr with exit code 2
(:func:`fail`), before a run folder, a recording or an export folder exists.
"""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Any

import torch

from hybridmimic_rl.motion.cli import EXIT_BAD_INPUT, one_line
from hybridmimic_rl.rl.checkpoint import check_compatible, load_checkpoint


class InputError(ValueError):
    """A bad command-line input found before anything was built or written."""


def fail(prog: str, err: object) -> int:
    """Print ``prog: error: <err>`` as one line on stderr; returns exit code 2."""
    import sys

    print(f"{prog}: error: {one_line(err)}", file=sys.stderr)
    return EXIT_BAD_INPUT


def check_device(device: str, key: str = "device") -> None:
    """``cpu``, ``cuda`` or ``cuda:<i>`` of a CUDA device this process sees."""
    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError):
        dev = None
    if dev is None or dev.type not in ("cpu", "cuda") or (dev.type == "cpu" and dev.index is not None):
        raise InputError(f"{key}={device!r}: expected 'cpu', 'cuda' or 'cuda:<index>'")
    if dev.type != "cuda":
        return
    if not torch.cuda.is_available():
        raise InputError(f"{key}={device!r}: torch sees no CUDA device on this machine; use {key}=cpu")
    count = torch.cuda.device_count()
    if dev.index is not None and dev.index >= count:
        raise InputError(f"{key}={device!r}: only {count} CUDA device(s) visible (cuda:0..cuda:{count - 1})")


def check_clip(motion: str, key: str = "env.command.motion") -> None:
    """The clip (built-in name, mocap name or file) or every clip of a motion set
    (``motion.motion_set``: the error names the set and the clip) loads: exists, is complete,
    finite, fps > 0."""
    from hybridmimic_rl.motion.motion_set import load_motion_set

    try:
        load_motion_set(motion)
    except (OSError, ValueError, pickle.UnpicklingError) as e:  # missing / truncated / NaN / bad format
        text = str(e)
        raise InputError(f"{key}: {text}" if str(motion) in text else f"{key}={motion}: {text}") from None


def check_resume(
    path: str, task: str, variant: str, agent_cfg: dict, env_cfg: dict | None = None
) -> None:
    """``resume=`` names a readable checkpoint of this task and variant whose network sizes are
    those of the run's config (the full shape check runs again in ``HybridRunner.load``) and, given
    the run's plain ``env_cfg``, whose action bases (``actions.joint_pos_base`` and
    ``actions.xdot_base``: what a zero action commands) are the run's: the same weights under
    another base command other targets."""
    from hybridmimic_rl.rl.policy import stored_env_cfg

    ckpt = load_checkpoint(path)
    check_compatible(ckpt, task, variant, path)
    if env_cfg is not None:
        stored = stored_env_cfg(ckpt["infos"])["actions"]
        for key in ("joint_pos_base", "xdot_base"):
            had, now = stored[key], env_cfg.get("actions", {}).get(key)
            if now is not None and had != now:
                raise InputError(
                    f"resume={path}: the checkpoint was trained with env.actions.{key}={had}, "
                    f"this run's config has {now}; pass env.actions.{key}={had} to resume it"
                )
    stored = ckpt["infos"]["agent_cfg"]
    for net in ("actor", "critic"):
        a = (stored.get(net) or {}).get("hidden_dims")
        b = (agent_cfg.get(net) or {}).get("hidden_dims")
        if a is not None and b is not None and [int(d) for d in a] != [int(d) for d in b]:
            raise InputError(
                f"resume={path}: the checkpoint's {net}.hidden_dims are {list(a)}, this run's config "
                f"has {list(b)}; pass {net}.hidden_dims=[{','.join(str(d) for d in a)}] to resume it"
            )


def check_run_lengths(agent_cfg: Any) -> None:
    """``max_iterations``, ``save_interval`` and ``num_steps_per_env`` are positive integers."""
    for key, what in (
        ("max_iterations", "a positive number of iterations"),
        ("save_interval", "a positive number of iterations between checkpoints"),
        ("num_steps_per_env", "a positive number of env steps per iteration"),
    ):
        value = agent_cfg.get(key) if isinstance(agent_cfg, dict) else getattr(agent_cfg, key, None)
        if value is None:
            continue
        if not isinstance(value, int) or isinstance(value, bool) or value < 1:
            raise InputError(f"{key}={value}: must be {what} (>= 1)")


def clip_label(motion: str) -> str:
    """A clip's name for run names: a library name as is, a file's stem; characters other than
    letters, digits, ``_ . -`` become ``_``."""
    from hybridmimic_rl.motion.library import BUILTIN_MOTIONS, mocap_motions

    text = motion if motion in BUILTIN_MOTIONS or motion in mocap_motions() else Path(motion).stem
    return "".join(c if c.isalnum() or c in "_.-" else "_" for c in text) or "clip"
