"""The clip library as task names: which clips exist and what each one's tasks are called.

Three sources of clips, each clip giving the four variants' tasks ``T1-<Name>-<Variant>`` (+
``-Play``), and motion sets (:mod:`hybridmimic_rl.motion.motion_set`), whose tasks train one
policy on all their clips, named the same way (``data/motion_sets/paper7.yaml`` -> ``T1-Paper7-*``;
``tasks.register_motion_set`` for a set file of your own, named after its ``name`` or stem):

=================================  ==========================  ================================
source                             name rule                   example
=================================  ==========================  ================================
built-in clips (``data/motions``)  CamelCase of the name       ``walk_to_kneel`` -> ``WalkToKneel``
mocap clips (``data/motions/       CamelCase of the motion,    ``walk_cmu`` -> ``WalkCMU``
mocap/<motion>_<source>.npz``)     the source tag upper case
a user's folder                    CamelCase of the file stem  ``my_clip.npz`` -> ``MyClip``
=================================  ==========================  ================================

CamelCase splits the stem at ``_``, ``-``, ``.`` and spaces and upper-cases each part's first
letter (the rest stays as written: ``myClip`` -> ``MyClip``). Names are compared
case-insensitively: two clips whose names differ only in case are a collision.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path

from hybridmimic_rl.motion.library import BUILTIN_MOTIONS, MOCAP_DIR, MOTION_DIR, mocap_motions
from hybridmimic_rl.motion.motion_set import CLIP_SUFFIXES, SET_SUFFIXES, MotionSetError, builtin_sets
from hybridmimic_rl.motion.motion_set import read_set_file as _read_set_file

CLIPS_ENV_VAR = "HYBRIDMIMIC_CLIPS"
# CLIP_SUFFIXES: the files ``load_motion`` reads directly (BVH needs retargeting first)
RETARGET_CMD = "python -m hybridmimic_rl.motion.retarget_cli DIR_IN DIR_OUT"
_STEM = re.compile(r"[A-Za-z0-9]+(?:[_\-. ]+[A-Za-z0-9]+)*")


class TaskRegistrationError(ValueError):
    """A task or clip that cannot be registered (bad name, collision, missing folder)."""


@dataclass(frozen=True)
class ClipSource:
    """One library clip: ``name`` (the task id's middle part), ``motion`` (the value of
    ``env.command.motion``: a library name or an absolute file path) and ``origin`` (a
    human-readable source: ``built-in data/motions/walk.npz``, ``mocap ...``, ``folder ...``).
    Two sources are the same clip when name and motion agree (however it was registered)."""

    name: str
    motion: str
    origin: str = field(compare=False)


def camel_case(stem: str, upper_last: bool = False) -> str:
    """``walk_to_kneel`` -> ``WalkToKneel`` (``upper_last``: ``walk_cmu`` -> ``WalkCMU``)."""
    if not isinstance(stem, str) or not _STEM.fullmatch(stem):
        raise TaskRegistrationError(
            f"clip name {stem!r} cannot name a task: use ASCII letters and digits, parts separated "
            "by _ - . or spaces"
        )
    parts = re.split(r"[_\-. ]+", stem)
    if upper_last and len(parts) > 1:
        parts[-1] = parts[-1].upper()
    return "".join(p[:1].upper() + p[1:] for p in parts)


def _rel(path: Path) -> str:
    try:
        return str(path.relative_to(MOTION_DIR.parents[1]))
    except ValueError:
        return str(path)


def library_sources() -> list[ClipSource]:
    """The built-in clips (whether generated or not) and the mocap clips present, in that order."""
    out = [
        ClipSource(camel_case(m), m, f"built-in {_rel(MOTION_DIR / (m + '.npz'))}") for m in BUILTIN_MOTIONS
    ]
    out += [
        ClipSource(camel_case(m, upper_last=True), m, f"mocap {_rel(MOCAP_DIR / (m + '.npz'))}")
        for m in mocap_motions()
    ]
    return out


def folder_sources(folder: str | Path) -> list[ClipSource]:
    """The clip files of a user's folder (not recursive; ``CLIP_SUFFIXES``), sorted by file name.
    Raises :class:`TaskRegistrationError` for a missing folder, one without clip files, a BVH file
    (retarget it first) or a file name that cannot name a task."""
    path = Path(folder).expanduser()
    if not path.is_dir():
        raise TaskRegistrationError(f"clip folder {str(folder)!r} is not a directory")
    path = path.resolve()
    files = sorted(p for p in path.iterdir() if p.is_file())
    bvh = [p.name for p in files if p.suffix.lower() == ".bvh"]
    if bvh:
        raise TaskRegistrationError(
            f"clip folder {str(path)!r} holds BVH files ({', '.join(bvh[:3])}): retarget them to "
            f"clips first (`{RETARGET_CMD}`) and register the output folder"
        )
    clips = [p for p in files if p.suffix.lower() in CLIP_SUFFIXES]
    if not clips:
        raise TaskRegistrationError(
            f"clip folder {str(path)!r} holds no clip files ({', '.join(CLIP_SUFFIXES)})"
        )
    return [ClipSource(camel_case(p.stem), str(p), f"folder {p}") for p in clips]


def file_source(path: str | Path, name: str | None = None) -> ClipSource:
    """One clip file as a library clip, named ``name`` or by its stem."""
    p = Path(path).expanduser()
    if not p.is_file():
        raise TaskRegistrationError(f"clip file {str(path)!r} does not exist")
    if p.suffix.lower() not in CLIP_SUFFIXES:
        raise TaskRegistrationError(
            f"clip file {str(path)!r}: extension {p.suffix!r} is not a clip ({', '.join(CLIP_SUFFIXES)})"
        )
    p = p.resolve()
    return ClipSource(camel_case(name if name is not None else p.stem), str(p), f"file {p}")


def env_var_folders() -> list[str]:
    """The folders named by ``$HYBRIDMIMIC_CLIPS`` (``os.pathsep``-separated; empty parts skipped)."""
    return [part for part in os.environ.get(CLIPS_ENV_VAR, "").split(os.pathsep) if part.strip()]


def set_sources() -> list[ClipSource]:
    """The built-in motion sets (``data/motion_sets/*.yaml``): ``motion`` is the set's name."""
    return [ClipSource(camel_case(n), n, f"built-in set {_rel(p)}") for n, p in builtin_sets().items()]


def set_file_source(path: str | Path, name: str | None = None) -> ClipSource:
    """A motion-set file of one's own (YAML / JSON) as a task source, named ``name``, else the
    file's ``name`` key, else its stem; the file is read (and its entries checked) now."""
    p = Path(path).expanduser()
    if p.suffix.lower() not in SET_SUFFIXES:
        raise TaskRegistrationError(
            f"motion set file {str(path)!r}: extension {p.suffix!r} is not a set file "
            f"({', '.join(SET_SUFFIXES)})"
        )
    try:
        mset = _read_set_file(p)
    except MotionSetError as e:
        raise TaskRegistrationError(str(e)) from None
    p = p.resolve()
    return ClipSource(camel_case(name if name is not None else mset.name), str(p), f"set file {p}")
