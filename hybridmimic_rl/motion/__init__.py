"""hybridmimic_rl.motion: reference clips (format, FK, importers, resampling, built-in library)."""

from .clip import (
    DEFAULT_CONTACT_HEIGHT,
    DEFAULT_CONTACT_SPEED,
    JointLimitWarning,
    MotionClip,
    MotionFormatError,
    check_joint_limits,
    clip_from_trajectory,
    load_clip,
    reorder_joints,
    save_clip,
    validate_clip,
)
from .library import BUILTIN_DURATIONS, BUILTIN_MOTIONS, load_motion
from .resample import POLICY_FPS, resample_clip

__all__ = [
    "BUILTIN_DURATIONS",
    "BUILTIN_MOTIONS",
    "POLICY_FPS",
    "load_motion",
    "resample_clip",
    "DEFAULT_CONTACT_HEIGHT",
    "DEFAULT_CONTACT_SPEED",
    "JointLimitWarning",
    "MotionClip",
    "MotionFormatError",
    "check_joint_limits",
    "clip_from_trajectory",
    "load_clip",
    "reorder_joints",
    "save_clip",
    "validate_clip",
]
