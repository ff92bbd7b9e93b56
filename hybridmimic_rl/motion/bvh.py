"""BVH motion-capture files: parser and forward kinematics (CMU / cgspeed conventions).

Supported: one ROOT with 6 channels (3 positions + 3 rotations), joints with 3 rotation channels,
``End Site`` leaves, rotations in degrees composed in the listed channel order
(``Zrotation Yrotation Xrotation`` -> ``R = Rz Ry Rx``), parent-frame offsets. Errors name the file
and line: unexpected tokens in the hierarchy, a channel count other than 3/6, motion lines with
the wrong number of values, fewer motion lines than ``Frames:`` says.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np


class BVHError(ValueError):
    """A malformed BVH file (the message names the file and line)."""


@dataclass(frozen=True)
class BVHJoint:
    name: str
    parent: int  # -1 for the root
    offset: np.ndarray  # (3,) in file units, parent frame
    channels: tuple[str, ...]  # e.g. ("Xposition", ..., "Zrotation", "Yrotation", "Xrotation")
    end_site: np.ndarray | None  # (3,) offset of the End Site child, if any


@dataclass(frozen=True)
class BVHMotion:
    path: str
    joints: tuple[BVHJoint, ...]
    frame_time: float
    frames: np.ndarray  # (F, C) channel values as in the file

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    def index(self, name: str) -> int:
        if name not in self.names:
            raise BVHError(f"{self.path}: joint {name!r} not in the hierarchy ({', '.join(self.names)})")
        return self.names.index(name)


_ROT_AXES = {"Xrotation": 0, "Yrotation": 1, "Zrotation": 2}
_POS_AXES = {"Xposition": 0, "Yposition": 1, "Zposition": 2}


def _lines(path: Path) -> list[tuple[int, list[str]]]:
    out = []
    with open(path, encoding="utf-8", errors="strict") as f:
        for i, line in enumerate(f, start=1):
            tok = line.split()
            if tok:
                out.append((i, tok))
    return out


def parse_bvh(path: str | Path) -> BVHMotion:
    """Read a BVH file; see the module docstring for what is accepted."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: BVH file not found")
    lines = _lines(path)
    src = str(path)
    if not lines or lines[0][1][0] != "HIERARCHY":
        raise BVHError(f"{src}:{lines[0][0] if lines else 1}: expected 'HIERARCHY'")
    joints: list[BVHJoint] = []
    stack: list[int] = []  # joint indices of the open blocks (-2 marks an End Site block)
    pending: dict | None = None
    k = 1
    while k < len(lines):
        ln, tok = lines[k]
        head = tok[0]
        if head in ("ROOT", "JOINT"):
            if (head == "ROOT") != (not joints):
                raise BVHError(f"{src}:{ln}: unexpected {head} (one ROOT first, then JOINTs)")
            if len(tok) != 2:
                raise BVHError(f"{src}:{ln}: {head} needs exactly one name, got {tok[1:]}")
            parent = stack[-1] if stack else -1
            if parent == -2:
                raise BVHError(f"{src}:{ln}: JOINT inside an End Site")
            pending = {"name": tok[1], "parent": parent, "line": ln}
        elif head == "End":
            if len(tok) != 2 or tok[1] != "Site" or not stack or stack[-1] < 0:
                raise BVHError(f"{src}:{ln}: 'End Site' must be a child of a joint")
            pending = {"end_of": stack[-1], "line": ln}
        elif head == "{":
            if pending is None:
                raise BVHError(f"{src}:{ln}: '{{' without a ROOT/JOINT/End Site")
            if "end_of" in pending:
                stack.append(-2)
                pending = {"end_site_block": pending["end_of"]}
            else:
                joints.append(BVHJoint(pending["name"], pending["parent"], np.zeros(3), (), None))
                stack.append(len(joints) - 1)
                pending = None
        elif head == "}":
            if not stack:
                raise BVHError(f"{src}:{ln}: unbalanced '}}'")
            stack.pop()
            pending = None
        elif head == "OFFSET":
            if len(tok) != 4:
                raise BVHError(f"{src}:{ln}: OFFSET needs 3 numbers, got {len(tok) - 1}")
            off = _floats(tok[1:], src, ln)
            if pending is not None and "end_site_block" in pending:
                j = pending["end_site_block"]
                old = joints[j]
                joints[j] = BVHJoint(old.name, old.parent, old.offset, old.channels, off)
            elif stack and stack[-1] >= 0:
                j = stack[-1]
                joints[j] = BVHJoint(joints[j].name, joints[j].parent, off, joints[j].channels, None)
            else:
                raise BVHError(f"{src}:{ln}: OFFSET outside a joint")
        elif head == "CHANNELS":
            if not stack or stack[-1] < 0:
                raise BVHError(f"{src}:{ln}: CHANNELS outside a joint")
            j = stack[-1]
            try:
                n = int(tok[1])
            except (IndexError, ValueError):
                raise BVHError(f"{src}:{ln}: CHANNELS needs a count") from None
            names = tuple(tok[2:])
            want = 6 if joints[j].parent == -1 else 3
            if n != want or len(names) != n:
                raise BVHError(
                    f"{src}:{ln}: joint {joints[j].name!r} has {n} channels ({len(names)} named); "
                    f"expected {want}"
                )
            for c in names:
                if c not in _ROT_AXES and not (c in _POS_AXES and want == 6):
                    raise BVHError(f"{src}:{ln}: unknown channel {c!r} for joint {joints[j].name!r}")
            if sum(c in _ROT_AXES for c in names) != 3:
                raise BVHError(f"{src}:{ln}: joint {joints[j].name!r} needs 3 rotation channels, got {names}")
            old = joints[j]
            joints[j] = BVHJoint(old.name, old.parent, old.offset, names, old.end_site)
        elif head == "MOTION":
            if stack:
                raise BVHError(f"{src}:{ln}: MOTION before the hierarchy was closed")
            break
        else:
            raise BVHError(f"{src}:{ln}: unexpected token {head!r} in the hierarchy")
        k += 1
    else:
        raise BVHError(f"{src}: no MOTION section")
    if not joints:
        raise BVHError(f"{src}: empty hierarchy")
    for j in joints:
        if not j.channels:
            raise BVHError(f"{src}: joint {j.name!r} has no CHANNELS line")
    nchan = sum(len(j.channels) for j in joints)
    if k + 2 >= len(lines) + 1:
        raise BVHError(f"{src}: truncated after MOTION")
    ln, tok = lines[k + 1] if k + 1 < len(lines) else (lines[k][0] + 1, [])
    if len(tok) != 2 or tok[0] != "Frames:":
        raise BVHError(f"{src}:{ln}: expected 'Frames: N'")
    n_frames = int(_floats(tok[1:], src, ln)[0])
    ln, tok = lines[k + 2] if k + 2 < len(lines) else (ln + 1, [])
    if len(tok) != 3 or tok[:2] != ["Frame", "Time:"]:
        raise BVHError(f"{src}:{ln}: expected 'Frame Time: dt'")
    frame_time = float(_floats(tok[2:], src, ln)[0])
    if not frame_time > 0:
        raise BVHError(f"{src}:{ln}: Frame Time must be > 0, got {frame_time}")
    body = lines[k + 3 :]
    if len(body) < n_frames:
        last = body[-1][0] if body else ln
        raise BVHError(f"{src}:{last}: truncated motion: {len(body)} frame lines, 'Frames:' says {n_frames}")
    frames = np.empty((n_frames, nchan))
    for i, (fl, ft) in enumerate(body[:n_frames]):
        if len(ft) != nchan:
            raise BVHError(f"{src}:{fl}: frame {i} has {len(ft)} values, expected {nchan}")
        frames[i] = _floats(ft, src, fl)
    return BVHMotion(src, tuple(joints), frame_time, frames)


def _floats(tok: list[str], src: str, ln: int) -> np.ndarray:
    try:
        out = np.array([float(x) for x in tok])
    except ValueError:
        raise BVHError(f"{src}:{ln}: expected numbers, got {' '.join(tok)}") from None
    if not np.all(np.isfinite(out)):
        raise BVHError(f"{src}:{ln}: non-finite number")
    return out


def _axis_rot(axis: int, ang: np.ndarray) -> np.ndarray:
    c, s = np.cos(ang), np.sin(ang)
    R = np.zeros(ang.shape + (3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R[..., axis, axis] = 1.0
    R[..., i, i] = c
    R[..., j, j] = c
    R[..., i, j] = -s
    R[..., j, i] = s
    return R


def forward_kinematics(motion: BVHMotion) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World joint positions ``(F, J, 3)``, rotations ``(F, J, 3, 3)`` (file units and axes) and
    End Site positions ``(F, J, 3)`` (NaN for joints without one)."""
    F, J = motion.frames.shape[0], len(motion.joints)
    pos = np.empty((F, J, 3))
    rot = np.empty((F, J, 3, 3))
    ends = np.full((F, J, 3), np.nan)
    col = 0
    for j, jt in enumerate(motion.joints):
        vals = motion.frames[:, col : col + len(jt.channels)]
        col += len(jt.channels)
        R = np.broadcast_to(np.eye(3), (F, 3, 3)).copy()
        local_t = np.zeros((F, 3))
        for c, name in enumerate(jt.channels):
            if name in _ROT_AXES:
                R = R @ _axis_rot(_ROT_AXES[name], np.deg2rad(vals[:, c]))
            else:
                local_t[:, _POS_AXES[name]] = vals[:, c]
        if jt.parent < 0:
            pos[:, j] = jt.offset + local_t
            rot[:, j] = R
        else:
            pos[:, j] = pos[:, jt.parent] + np.einsum("fab,b->fa", rot[:, jt.parent], jt.offset)
            rot[:, j] = rot[:, jt.parent] @ R
        if jt.end_site is not None:
            ends[:, j] = pos[:, j] + np.einsum("fab,b->fa", rot[:, j], jt.end_site)
    return pos, rot, ends
