"""Motion sets: one task, many clips (issue 25). A set is what ``env.command.motion`` names.

``command.motion`` is one string; :func:`resolve_motion_set` reads it as

=========================================  ==========================================================
value                                      set
=========================================  ==========================================================
a library clip or a clip file              that clip alone (the single-clip task *is* a one-clip set)
  (``walk``, ``walk_cmu``, ``x/take.npz``)
a built-in set name (``paper7``)           ``data/motion_sets/<name>.yaml`` (:data:`SET_DIR`)
a comma-separated list                     those clips, ``name:weight`` for a weight other than 1
  (``walk,kick:2,x/take.npz``)             (a library name or a file path each)
a folder                                   every clip file in it (:data:`CLIP_SUFFIXES`, not
                                           recursive), sorted by file name, weight 1
a ``.yaml`` / ``.yml`` / ``.json`` file    a dataset file (below)
=========================================  ==========================================================

Dataset file (YAML or JSON, the same keys; paths relative to the file's folder)::

    name: locomotion          # optional (default: the file's stem)
    fps: 50                   # optional: the rate every clip is resampled to (default 50, the policy
                              # rate; null: as stored, our .npz clips only)
    clips:
      - walk                  # a library name or a clip file, weight 1
      - motion: sidestep
        weight: 2.0           # relative sampling weight (> 0; normalised over the set)
        fps: 30               # this clip's rate (the env interpolates each clip at its own rate)
        name: side            # its name in logs, evaluation tables and ``play.py --clip`` (default:
                              # the library name or the file's stem)

Every clip name of a set is unique. A clip that cannot be loaded, a key that is not known, a
weight that is not a positive number: :class:`MotionSetError`, one line naming the set and the
clip (a single clip keeps the loader's own error). A set's weights are the prior of the adaptive
sampler (``envs.commands.AdaptiveSampler``): without failures, an episode starts on clip ``c``
with probability ``w_c`` and at a uniform phase of it.
"""

from __future__ import annotations

import json
import math
import pickle
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .clip import MotionClip
from .library import BUILTIN_MOTIONS, REPO_ROOT, load_motion, mocap_motions
from .resample import POLICY_FPS

SET_DIR = REPO_ROOT / "data" / "motion_sets"
SET_SUFFIXES: tuple[str, ...] = (".yaml", ".yml", ".json")
CLIP_SUFFIXES: tuple[str, ...] = (".npz", ".csv", ".pkl", ".pickle")  # files load_motion reads
ENTRY_KEYS = ("motion", "weight", "name", "fps")
FILE_KEYS = ("name", "fps", "clips")
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.\-]*")
_LOAD_ERRORS = (OSError, ValueError, KeyError, pickle.UnpicklingError)


class MotionSetError(ValueError):
    """A motion set that cannot be read or loaded; the message (one line) names the set and clip."""


@dataclass(frozen=True)
class SetEntry:
    """One clip of a set: its ``name`` in the set, ``motion`` (a library name or an absolute file
    path: what ``load_motion`` takes), relative ``weight`` and the ``fps`` it is resampled to
    (None: as stored)."""

    name: str
    motion: str
    weight: float = 1.0
    fps: float | None = POLICY_FPS


@dataclass(frozen=True)
class MotionSet:
    """A resolved ``command.motion``: ``name`` (the set's, or the clip's for a single clip), the
    entries, and ``source`` (how it was given, for messages)."""

    name: str
    entries: tuple[SetEntry, ...]
    source: str

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(e.name for e in self.entries)

    @property
    def is_single(self) -> bool:
        return len(self.entries) == 1

    def entry(self, name: str) -> SetEntry:
        """The entry called ``name``; a :class:`MotionSetError` listing the set's clips otherwise."""
        for e in self.entries:
            if e.name == name:
                return e
        raise MotionSetError(f"{self.source}: no clip {name!r}; its clips: {', '.join(self.names)}")


@dataclass(frozen=True)
class ClipSet:
    """A loaded set: the clips in entry order with their names and normalised weights."""

    names: tuple[str, ...]
    clips: tuple[MotionClip, ...]
    weights: tuple[float, ...]

    def __len__(self) -> int:
        return len(self.clips)


# ------------------------------------------------------------------ resolution
def library_clip_names() -> tuple[str, ...]:
    return (*BUILTIN_MOTIONS, *mocap_motions())


def builtin_sets() -> dict[str, Path]:
    """The built-in sets: ``{name: file}`` of :data:`SET_DIR` (file stems, sorted)."""
    if not SET_DIR.is_dir():
        return {}
    files = sorted(p for p in SET_DIR.iterdir() if p.is_file() and p.suffix in SET_SUFFIXES)
    return {p.stem: p for p in files}


def clip_name(motion: str) -> str:
    """Default name of a clip in a set: the library name, else the file's stem."""
    return motion if motion in library_clip_names() else Path(motion).stem


def resolve_motion_set(spec: str) -> MotionSet:
    """``command.motion`` as a :class:`MotionSet` (see the module docstring for the forms)."""
    if not isinstance(spec, str) or not spec.strip():
        raise MotionSetError(f"command.motion must be a non-empty string, got {spec!r}")
    spec = spec.strip()
    if spec in library_clip_names():
        return MotionSet(spec, (SetEntry(spec, spec),), f"clip {spec!r}")
    sets = builtin_sets()
    if spec in sets:
        return read_set_file(sets[spec], f"built-in set {spec!r} ({_rel(sets[spec])})")
    if "," in spec:
        return _list_set(spec)
    path = Path(spec).expanduser()
    if path.is_dir():
        return folder_set(path)
    if path.suffix.lower() in SET_SUFFIXES:
        return read_set_file(path)
    return MotionSet(clip_name(spec), (SetEntry(clip_name(spec), spec),), f"clip {spec!r}")


def _rel(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(REPO_ROOT))
    except ValueError:
        return str(path)


def _list_set(spec: str) -> MotionSet:
    source = f"motion set {spec!r}"
    entries = []
    for i, item in enumerate(p.strip() for p in spec.split(",")):
        if not item:
            raise MotionSetError(f"{source}: item {i} is empty")
        motion, weight = item, 1.0
        head, sep, tail = item.rpartition(":")
        if sep and head:
            try:
                motion, weight = head, float(tail)
            except ValueError:
                motion = item  # a path with a colon, no weight
        entries.append(_entry(source, f"item {i}", motion, weight, POLICY_FPS, None, None))
    return _make_set(source, "+".join(e.name for e in entries), entries)


def folder_set(folder: Path) -> MotionSet:
    """Every clip file of ``folder`` (sorted by file name), weight 1."""
    folder = folder.resolve()
    source = f"motion set folder {str(folder)!r}"
    files = sorted(p for p in folder.iterdir() if p.is_file())
    bvh = [p.name for p in files if p.suffix.lower() == ".bvh"]
    if bvh:
        raise MotionSetError(
            f"{source} holds BVH files ({', '.join(bvh[:3])}): retarget them first "
            "(python -m hybridmimic_rl.motion.retarget_cli DIR_IN DIR_OUT)"
        )
    clips = [p for p in files if p.suffix.lower() in CLIP_SUFFIXES]
    if not clips:
        raise MotionSetError(f"{source} holds no clip files ({', '.join(CLIP_SUFFIXES)})")
    entries = [_entry(source, p.name, str(p), 1.0, POLICY_FPS, None, None) for p in clips]
    return _make_set(source, folder.name, entries)


def read_set_file(path: Path, source: str | None = None) -> MotionSet:
    """A dataset file (YAML or JSON, the module docstring's keys)."""
    path = Path(path).expanduser()
    source = source or f"motion set file {str(path)!r}"
    if not path.is_file():
        raise MotionSetError(f"{source}: file not found")
    import yaml

    text = path.read_text()
    try:
        data = json.loads(text) if path.suffix.lower() == ".json" else yaml.safe_load(text)
    except (json.JSONDecodeError, yaml.YAMLError) as e:
        reason = " ".join(str(e).split())  # the parser's message, on one line
        raise MotionSetError(f"{source}: not valid {path.suffix[1:].upper()}: {reason}") from None
    if not isinstance(data, dict):
        raise MotionSetError(f"{source}: expected a mapping with a 'clips' list, got {type(data).__name__}")
    unknown = [k for k in data if k not in FILE_KEYS]
    if unknown:
        raise MotionSetError(f"{source}: unknown key {unknown[0]!r} (keys: {', '.join(FILE_KEYS)})")
    clips = data.get("clips")
    if not isinstance(clips, list) or not clips:
        raise MotionSetError(f"{source}: 'clips' must be a non-empty list")
    fps = _fps(source, "fps", data.get("fps", POLICY_FPS))
    entries = []
    for i, item in enumerate(clips):
        where = f"clips[{i}]"
        if isinstance(item, str):
            item = {"motion": item}
        if not isinstance(item, dict):
            raise MotionSetError(f"{source}: {where} must be a clip name / file or a mapping")
        bad = [k for k in item if k not in ENTRY_KEYS]
        if bad:
            raise MotionSetError(f"{source}: {where}: unknown key {bad[0]!r} (keys: {', '.join(ENTRY_KEYS)})")
        if not isinstance(item.get("motion"), str) or not item["motion"].strip():
            raise MotionSetError(f"{source}: {where}: 'motion' must name a clip (library name or file)")
        clip_fps = _fps(source, f"{where}.fps", item["fps"]) if "fps" in item else fps
        entries.append(
            _entry(source, where, item["motion"].strip(), item.get("weight", 1.0), clip_fps, item.get("name"),
                   path.parent)
        )  # fmt: skip
    name = data.get("name", path.stem)
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise MotionSetError(f"{source}: 'name' {name!r} must be letters, digits, _ . -")
    return _make_set(source, name, entries)


def _fps(source: str, key: str, value: Any) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 1.0 <= float(value) <= 1000.0:
        raise MotionSetError(f"{source}: {key} must be a frame rate in [1, 1000] Hz or null, got {value!r}")
    return float(value)


def _entry(source, where, motion, weight, fps, name, base: Path | None) -> SetEntry:
    if motion not in library_clip_names():
        p = Path(motion).expanduser()
        motion = str((base / p if base is not None and not p.is_absolute() else p).resolve())
    if isinstance(weight, bool) or not isinstance(weight, (int, float)) or not (
        math.isfinite(weight) and weight > 0
    ):
        raise MotionSetError(f"{source}: {where}: weight must be a number > 0, got {weight!r}")
    name = clip_name(motion) if name is None else name
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise MotionSetError(f"{source}: {where}: clip name {name!r} must be letters, digits, _ . -")
    return SetEntry(name, motion, float(weight), fps)


def _make_set(source: str, name: str, entries: Sequence[SetEntry]) -> MotionSet:
    seen: set[str] = set()
    for e in entries:
        if e.name in seen:
            raise MotionSetError(f"{source}: two clips are named {e.name!r}; give one a 'name'")
        seen.add(e.name)
    return MotionSet(name, tuple(entries), source)


# ------------------------------------------------------------------ loading
def load_entries(mset: MotionSet) -> ClipSet:
    """Load every clip of ``mset``. A set's failing clip is a :class:`MotionSetError` naming the
    set and the clip; a single clip raises the loader's own error."""
    clips = []
    for e in mset.entries:
        try:
            clips.append(load_motion(e.motion, fps_out=e.fps))
        except _LOAD_ERRORS as err:
            if mset.is_single:
                raise
            text = " ".join(str(err).split())
            raise MotionSetError(f"{mset.source}: clip {e.name!r} ({e.motion}): {text}") from None
    total = sum(e.weight for e in mset.entries)
    return ClipSet(mset.names, tuple(clips), tuple(e.weight / total for e in mset.entries))


def load_motion_set(spec: str) -> ClipSet:
    """``command.motion`` loaded: :func:`resolve_motion_set` then :func:`load_entries`."""
    return load_entries(resolve_motion_set(spec))


def as_clip_set(obj: Any, spec: str | None = None) -> ClipSet:
    """A :class:`ClipSet` from what ``MimicEnv(cfg, clip=...)`` accepts: a ``ClipSet``, or one
    ``MotionClip`` (named :func:`clip_name` of ``spec``, else ``clip``)."""
    if isinstance(obj, ClipSet):
        return obj
    if isinstance(obj, MotionClip) or hasattr(obj, "joint_pos"):
        return ClipSet((clip_name(spec) if spec else "clip",), (obj,), (1.0,))
    raise TypeError(f"clip must be a MotionClip or a ClipSet, got {type(obj).__name__}")
