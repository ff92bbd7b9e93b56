"""The reference of a deployed motion-set policy: a clip of its set, or several back to back.

The deploy loop (:func:`hybridmimic_rl.eval.deploy.run_deploy`) takes one clip object. For a
policy trained on a motion set, :func:`set_reference` builds it from the exported metadata alone
(``meta["env_layout"]["motion_set"]``: the training ``command.motion`` and its clip names): one
clip of the set by name, or a comma-separated sequence played back to back with ``blend_s``
seconds of blend between consecutive clips (:func:`hybridmimic_rl.motion.sequence.load_set_clips`).
The returned segments name the clip tracked at each time (``sequence.segment_at``).
"""

from __future__ import annotations

from collections.abc import Sequence

from hybridmimic_rl.motion.clip import MotionClip
from hybridmimic_rl.motion.sequence import load_set_clips


def set_reference(meta: dict, clips: str | Sequence[str], blend_s: float = 0.5) -> tuple[MotionClip, list]:
    """:func:`load_set_clips` of the set an exported policy was trained on (its metadata)."""
    info = (meta.get("env_layout") or {}).get("motion_set")
    if not info:
        raise ValueError("deploy metadata names no motion set (env_layout.motion_set): exported before sets")
    return load_set_clips(str(info["motion"]), clips, blend_s)
