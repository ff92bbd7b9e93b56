"""The reference of a deployed motion-set policy: a clip of its set, or several back to back.

The deploy loop (:func:`hybridmimic_rl.eval.deploy.run_deploy`) takes one clip object. For a
policy trained on a motion set, :func:`set_reference` builds it from the exported metadata alone
(``meta["env_layout"]["motion_set"]``: the training ``command.motion`` and its clip names): one
clip of the set by name, or a comma-separated sequence played back to back with ``blend_s``
seconds of blend between consecutive clips (:func:`hybridmimic_rl.motion.sequence.concat_clips`).
The returned segments name the clip tracked at each time (``sequence.segment_at``).
"""

from __future__ import annotations

from collections.abc import Sequence

from hybridmimic_rl.motion.clip import MotionClip
from hybridmimic_rl.motion.sequence import Segment, concat_clips


def split_clips(clips: str | Sequence[str]) -> list[str]:
    """``"kick,jump"`` or ``["kick", "jump"]`` as a list of names (an error for an empty one)."""
    names = [c.strip() for c in clips.split(",")] if isinstance(clips, str) else [str(c) for c in clips]
    if not names or any(not n for n in names):
        raise ValueError(f"clips: expected one or more clip names separated by commas, got {clips!r}")
    return names


def load_set_clips(motion: str, clips: str | Sequence[str], blend_s: float = 0.5):
    """``(clip, segments)``: the named clips of the set ``motion`` (a ``command.motion`` value),
    each loaded as in training (its entry's rate), one after the other with ``blend_s`` s of blend;
    a name the set does not have is a ``MotionSetError`` listing its clips."""
    from hybridmimic_rl.motion.library import load_motion
    from hybridmimic_rl.motion.motion_set import resolve_motion_set

    mset = resolve_motion_set(motion)
    names = split_clips(clips)
    entries = [mset.entry(n) for n in names]
    loaded = [load_motion(e.motion, fps_out=e.fps) for e in entries]
    if len(loaded) == 1:
        return loaded[0], [Segment(names[0], 0.0, loaded[0].duration)]
    return concat_clips(loaded, names, blend_s)


def set_reference(meta: dict, clips: str | Sequence[str], blend_s: float = 0.5) -> tuple[MotionClip, list]:
    """:func:`load_set_clips` of the set an exported policy was trained on (its metadata)."""
    info = (meta.get("env_layout") or {}).get("motion_set")
    if not info:
        raise ValueError("deploy metadata names no motion set (env_layout.motion_set): exported before sets")
    return load_set_clips(str(info["motion"]), clips, blend_s)
