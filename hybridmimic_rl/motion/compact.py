"""Compact clip files: only what a retargeter or synthesiser solves (root pose + joint angles).

A full clip (:mod:`.clip`) also stores every body's pose and velocity: 1.3 kB per frame as
float32, 96 % of it derived by FK. A compact file keeps ``qpos`` and rebuilds the rest on load
with the same code that built the clip (:func:`~.clip.clip_from_trajectory`: FK, finite
differences, contact labels), so a loaded compact clip equals the full clip up to the float32
rounding of ``qpos``, at 1/10 of the size. The library's mocap clips use it.

Layout: the GMR npz fields (``fps``, ``root_pos (T,3)``, ``root_rot (T,4)`` **xyzw**,
``dof_pos (T,n)``, ``joint_names (n,)``) plus ``meta`` (a JSON string, provenance) and
``contact_height`` / ``contact_speed`` (the labeller's thresholds). Any GMR-npz reader can open
it; ours is :func:`.importers.read_gmr`, which also reads ``meta``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from hybridmimic_rl.math.quat_np import wxyz_to_xyzw

from .clip import MotionClip, atomic_savez, validate_clip


def save_compact(clip: MotionClip, path: str | Path) -> Path:
    """Write ``clip``'s root pose and joints (float32) and its meta to ``path``, atomically
    (temporary file in the same folder, then rename: a failed write leaves nothing)."""
    path = Path(path)
    validate_clip(clip, str(path))
    arrays = {
        "fps": np.array(float(clip.fps)),
        "root_pos": np.ascontiguousarray(clip.root_pos_w, dtype=np.float32),
        "root_rot": np.ascontiguousarray(wxyz_to_xyzw(clip.root_quat_w), dtype=np.float32),
        "dof_pos": np.ascontiguousarray(clip.joint_pos, dtype=np.float32),
        "joint_names": np.array(list(clip.joint_names), dtype=str),
        "meta": np.array(json.dumps(clip.meta)),
    }
    for key in ("contact_height", "contact_speed"):
        if key in clip.meta:
            arrays[key] = np.array(float(clip.meta[key]))
    return atomic_savez(path, arrays)


def load_compact(path: str | Path, fps_out: float | None = None) -> MotionClip:
    """A compact (or any GMR npz) file as a full clip at ``fps_out`` (None: its own rate), with
    the contact thresholds it was labelled with."""
    from .importers import read_gmr, trajectory_to_clip

    traj = read_gmr(path)
    kw = {k: float(traj.meta[k]) for k in ("contact_height", "contact_speed") if k in traj.meta}
    return trajectory_to_clip(traj, traj.fps if fps_out is None else fps_out, **kw)
