"""Clips played back to back: one reference clip made of several, with a blend between them.

``play.py --clip kick,jump`` and the deploy loop track a policy trained on a motion set through a
sequence of its clips. :func:`concat_clips` builds one :class:`~hybridmimic_rl.motion.MotionClip`:

1. every clip is brought to the highest frame rate among them (:func:`~.resample.resample_clip`);
2. each next clip is moved so that it starts where the sequence ends: its root trajectory is
   turned about z by the heading difference ``yaw(q_end q_start^-1)`` and shifted so that its first
   root position is the sequence's last one in x-y (its own heights are kept), as BeyondMimic
   re-anchors a reference to the robot;
3. ``blend_s`` seconds of frames go between the two: joint angles and root position move from
   the sequence's last frame to the next clip's first (moved) frame along a smoothstep
   ``3s^2 - 2s^3``, the root orientation by slerp with the same weight;
4. the whole trajectory is rebuilt once (:func:`~.clip.clip_from_trajectory`: MuJoCo FK, finite
   difference velocities, contact labels by the clip rule), so bodies, velocities and contacts
   are consistent across the seams.

:class:`Segment` records what is tracked when (``name``: a clip's name, or ``"a->b"`` for a blend);
:func:`segment_at` names the segment of a time. :func:`load_set_clips` builds the sequence of named
clips of a motion set (``play.py --clip``, ``eval.deploy_set``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hybridmimic_rl.math.quat_np import quat_apply, quat_conj, quat_mul, yaw_quat

from .clip import MotionClip, clip_from_trajectory
from .library import load_motion
from .motion_set import MotionSetError, resolve_motion_set
from .resample import continuous_quats, resample_clip, slerp


@dataclass(frozen=True)
class Segment:
    """``[start_s, end_s)`` of the sequence is clip ``name`` (or the blend ``"a->b"``)."""

    name: str
    start_s: float
    end_s: float
    blend: bool = False


def concat_clips(
    clips: Sequence[MotionClip], names: Sequence[str], blend_s: float = 0.5
) -> tuple[MotionClip, list[Segment]]:
    """The clips back to back with ``blend_s`` s of blend between consecutive ones (see the module
    docstring); returns the sequence clip and its segments."""
    if not clips or len(clips) != len(names):
        raise ValueError(f"concat_clips: need one name per clip, got {len(clips)} clips, {len(names)} names")
    if not (np.isfinite(blend_s) and blend_s >= 0.0):
        raise ValueError(f"concat_clips: blend_s must be >= 0 s, got {blend_s}")
    fps = max(float(c.fps) for c in clips)
    clips = [c if abs(c.fps - fps) < 1e-9 else resample_clip(c, fps) for c in clips]
    pos, quat, jp = [clips[0].root_pos_w], [continuous_quats(clips[0].root_quat_w)], [clips[0].joint_pos]
    segments = [Segment(names[0], 0.0, clips[0].duration)]
    n_blend = int(round(blend_s * fps))
    t = clips[0].duration
    for prev, clip, name in zip(names[:-1], clips[1:], names[1:], strict=True):
        p_end, q_end, j_end = pos[-1][-1], quat[-1][-1], jp[-1][-1]
        q0 = clip.root_quat_w[0]
        turn = yaw_quat(quat_mul(q_end, quat_conj(q0)))
        turn_all = np.tile(turn, (clip.num_frames, 1))
        p = quat_apply(turn_all, clip.root_pos_w - clip.root_pos_w[0])
        p += np.array([p_end[0], p_end[1], clip.root_pos_w[0, 2]])
        q = continuous_quats(quat_mul(turn_all, clip.root_quat_w))
        if np.dot(q[0], q_end) < 0.0:
            q = -q
        if n_blend:
            s = np.arange(1, n_blend + 1) / (n_blend + 1)
            w = 3 * s**2 - 2 * s**3
            pos.append((1 - w)[:, None] * p_end + w[:, None] * p[0])
            jp.append((1 - w)[:, None] * j_end + w[:, None] * clip.joint_pos[0])
            quat.append(slerp(np.tile(q_end, (n_blend, 1)), np.tile(q[0], (n_blend, 1)), w))
            segments.append(Segment(f"{prev}->{name}", t, t + (n_blend + 1) / fps, blend=True))
            t += n_blend / fps
        t += 1.0 / fps  # the step from the last blend frame (or the previous clip) to this clip
        pos.append(p)
        quat.append(q)
        jp.append(clip.joint_pos)
        segments.append(Segment(name, t, t + clip.duration))
        t += clip.duration
    meta = {"sequence": [s.name for s in segments], "blend_s": n_blend / fps}
    seq = clip_from_trajectory(np.concatenate(pos), np.concatenate(quat), np.concatenate(jp), fps, meta=meta)
    return seq, segments


def segment_at(segments: Sequence[Segment], t: float) -> Segment:
    """The segment tracked at time ``t`` (s): the last one that starts at or before it."""
    best = segments[0]
    for s in segments:
        if s.start_s <= t + 1e-9:
            best = s
    return best


def split_clips(clips: str | Sequence[str]) -> list[str]:
    """``"kick,jump"`` or ``["kick", "jump"]`` as a list of names (an error for an empty one)."""
    names = [c.strip() for c in clips.split(",")] if isinstance(clips, str) else [str(c) for c in clips]
    if not names or any(not n for n in names):
        raise MotionSetError(f"clips: expected one or more clip names separated by commas, got {clips!r}")
    return names


def load_set_clips(motion: str, clips: str | Sequence[str], blend_s: float = 0.5):
    """``(clip, segments)``: the named clips of the set ``motion`` (a ``command.motion`` value),
    each loaded as in training (its entry's rate), one after the other with ``blend_s`` s of blend;
    a name the set does not have is a ``MotionSetError`` listing its clips."""
    mset = resolve_motion_set(motion)
    names = split_clips(clips)
    entries = [mset.entry(n) for n in names]
    loaded = [load_motion(e.motion, fps_out=e.fps) for e in entries]
    if len(loaded) == 1:
        return loaded[0], [Segment(names[0], 0.0, loaded[0].duration)]
    return concat_clips(loaded, names, blend_s)
