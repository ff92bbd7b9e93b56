"""Inputs of the sim-to-sim evaluation: the checkpoint, the clip both rollouts use (the training
clip unless allowed otherwise; for a checkpoint trained on a motion set, one clip of the set:
:func:`set_member`), the clip against the exported policy's robot, the clip length."""

from __future__ import annotations

import math
import pickle
from pathlib import Path

import numpy as np

from hybridmimic_rl.rl.preflight import InputError


class Sim2SimError(InputError):
    """Bad input to the evaluation (checkpoint, clip, option); the message names it."""


class ClipError(Sim2SimError):
    """A :class:`Sim2SimError` about the evaluated clip itself: it cannot be loaded, is not the
    training clip, does not fit the policy's robot, or is too short (for one policy step, for
    ``--steps``). A motion set's per-clip evaluation names the clip in front of these only
    (:func:`hybridmimic_rl.eval.per_clip.plan_per_clip`)."""


def same_clip(a, b) -> bool:
    return (
        a.joint_pos.shape == b.joint_pos.shape
        and float(a.fps) == float(b.fps)
        and np.allclose(a.joint_pos, b.joint_pos, atol=1e-6)
        and np.allclose(a.body_pos_w, b.body_pos_w, atol=1e-6)
    )


def load_inputs(
    ckpt_path: str | Path, motion: str | None, allow_other_motion: bool = False, ckpt: dict | None = None
):
    """Checkpoint + the clip both rollouts use, and whether that clip is the training clip
    (``True`` / ``False`` / ``None``: the training clip cannot be loaded to compare). ``ckpt``:
    the checkpoint already loaded from ``ckpt_path`` (else it is loaded here).

    Errors (naming the file) for a bad checkpoint, an unloadable clip, and a ``motion`` that
    differs from the checkpoint's training clip unless ``allow_other_motion``."""
    from hybridmimic_rl.motion.library import load_motion
    from hybridmimic_rl.rl.checkpoint import CheckpointError, load_checkpoint

    try:
        ckpt = ckpt if ckpt is not None else load_checkpoint(ckpt_path)
    except CheckpointError as e:
        raise Sim2SimError(str(e)) from e
    trained = ckpt["infos"]["env_cfg"].get("command", {}).get("motion")
    member = set_member(ckpt, ckpt_path, motion, allow_other_motion)  # trained on a motion set
    if member is not None:
        return ckpt, member[0], member[1], True
    if motion is None and trained is None:
        raise Sim2SimError(f"checkpoint {ckpt_path} names no motion (env_cfg.command.motion); pass --motion")
    try:
        trained_clip = load_motion(trained) if trained is not None else None
    except (OSError, ValueError, KeyError, pickle.UnpicklingError) as e:
        if motion is None:
            raise ClipError(
                f"the checkpoint's training clip {trained!r} cannot be loaded: {e}; pass --motion"
            ) from e
        trained_clip = None
    if motion is None:
        return ckpt, trained_clip, str(trained), True
    try:
        clip = load_motion(motion)
    except (OSError, ValueError, KeyError, pickle.UnpicklingError) as e:
        raise ClipError(f"motion clip {motion!r} cannot be loaded: {e}") from e
    same = None if trained_clip is None else same_clip(clip, trained_clip)
    if same is False and not allow_other_motion:
        raise ClipError(
            f"clip mismatch: --motion {motion!r} is not the clip checkpoint {ckpt_path} was trained on "
            f"({trained!r}); pass --allow-other-motion to evaluate on another clip"
        )
    return ckpt, clip, str(motion), same


def set_of_checkpoint(ckpt: dict):
    """The :class:`~hybridmimic_rl.motion.motion_set.MotionSet` a checkpoint was trained on when
    that is a set of two or more clips, else None (a clip, or a set that cannot be read)."""
    from hybridmimic_rl.motion.motion_set import MotionSetError, resolve_motion_set

    trained = ckpt["infos"]["env_cfg"].get("command", {}).get("motion")
    if trained is None:
        return None
    try:
        mset = resolve_motion_set(str(trained))
    except MotionSetError:
        return None  # not readable here: load_inputs reports the training clip as unverified
    return None if mset.is_single else mset


def set_member(ckpt: dict, ckpt_path, motion: str | None, allow_other_motion: bool = False):
    """For a checkpoint trained on a set: ``(clip, name)`` of the set's clip ``motion`` (loaded as
    in training: its entry's rate); None when the checkpoint was trained on one clip, or when
    ``motion`` is another clip and ``allow_other_motion``. A :class:`Sim2SimError` for no
    ``motion`` (one clip is evaluated at a time) and for another clip without
    ``allow_other_motion``."""
    from hybridmimic_rl.motion.library import load_motion

    mset = set_of_checkpoint(ckpt)
    if mset is None:
        return None
    if motion is None:
        raise Sim2SimError(
            f"checkpoint {ckpt_path} was trained on the motion set {mset.name!r} ({', '.join(mset.names)}): "
            "evaluate one clip with --motion CLIP, or run without --motion for the per-clip table"
        )
    hit = next((e for e in mset.entries if motion in (e.name, e.motion)), None)
    if hit is None:
        if allow_other_motion:
            return None
        raise ClipError(
            f"clip mismatch: --motion {motion!r} is not a clip of the set {mset.name!r} checkpoint "
            f"{ckpt_path} was trained on ({', '.join(mset.names)}); pass --allow-other-motion to "
            "evaluate on another clip"
        )
    try:
        return load_motion(hit.motion, fps_out=hit.fps), hit.name
    except (OSError, ValueError, KeyError) as e:
        raise ClipError(f"clip {hit.name!r} of the set {mset.name!r} cannot be loaded: {e}") from e


def check_clip(clip, meta: dict, name: str) -> None:
    """The clip must describe the robot the policy was exported for (joint and body order)."""
    if list(clip.joint_names) != list(meta["joint_names"]):
        raise ClipError(
            f"clip {name!r}: joint_names {list(clip.joint_names)} differ from the policy metadata's "
            f"{list(meta['joint_names'])}"
        )
    if "body_names" in meta and list(clip.body_names) != list(meta["body_names"]):
        raise ClipError(f"clip {name!r}: body_names differ from the policy metadata's")


def clip_steps(duration: float, policy_dt: float, steps: int | None) -> int:
    """Policy steps that stay inside the clip: the largest k with k dt + dt / 2 <= duration (the
    Play twin's time-out rule), or ``steps`` if given (an error if it runs past the clip)."""
    k_max = int(math.floor(duration / policy_dt - 0.5 + 1e-9))
    if k_max < 1:
        raise ClipError(f"clip of {duration:.3f} s is shorter than one policy step ({policy_dt} s)")
    if steps is not None and steps > k_max:
        raise ClipError(f"--steps {steps} runs past the clip ({k_max} policy steps of {policy_dt} s)")
    return steps if steps is not None else k_max
