"""Reference-clip format: :class:`MotionClip`, FK + velocities + contact labels, atomic npz I/O.

File format (``.npz``, no pickles, mjlab-compatible field names; world frame, z up, wxyz):

=================  ============  ==========================================================
field              shape         meaning
=================  ============  ==========================================================
``fps``            ``()``        frame rate (Hz), > 0
``joint_names``    ``(n,)``      hinge names (str); :func:`load_clip` maps them to the robot
``joint_pos``      ``(T, n)``    joint angles (rad)
``joint_vel``      ``(T, n)``    finite differences of ``joint_pos`` (rad/s)
``body_names``     ``(nb,)``     body names (str), world excluded; body 0 = root (``Trunk``)
``body_pos_w``     ``(T, nb, 3)`` body frame origins (m)
``body_quat_w``    ``(T, nb, 4)`` body orientations, wxyz, unit norm
``body_lin_vel_w`` ``(T, nb, 3)`` finite differences of ``body_pos_w`` (m/s)
``body_ang_vel_w`` ``(T, nb, 3)`` world-frame angular velocity from quaternion differences
``contact``        ``(T, 2)``    1.0 if the (left, right) foot is in contact, else 0.0
``meta``           ``()``        provenance, a JSON string (dict)
=================  ============  ==========================================================

Contact label of a foot (paper Sec. V, "foot height below 0.007 m"): the *lowest point of the
foot collision box* (``FOOT_GEOMS``; for a flat foot this equals the sole-site height) is below
``contact_height`` AND the speed of the foot's contact point (its lowest box corner,
:func:`~.fk.contact_point_velocity`) is below ``contact_speed``: for a flat foot the sole's speed;
a foot rolling about its toe edge (toe-off, a kneeling foot) is planted while that edge is still.

Joint limits: :func:`check_joint_limits` returns the violations; :func:`load_clip` turns a
non-empty result into a :class:`JointLimitWarning` (retargeted clips may graze a limit; that is
reported, never an error).
"""

from __future__ import annotations

import json
import os
import tempfile
import warnings
import zipfile
import zlib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from robots.t1.constants import BODY_NAMES, JOINT_NAMES

from .fk import angular_velocity_w, contact_point_velocity, finite_diff, forward_kinematics, joint_ranges

DEFAULT_CONTACT_HEIGHT = 0.007  # m, paper Sec. V (FCS baseline / Fig. caption)
DEFAULT_CONTACT_SPEED = 0.3  # m/s, sole-site speed below which a low foot counts as planted
QUAT_NORM_TOL = 1e-3
REQUIRED_FIELDS = (
    "fps",
    "joint_names",
    "joint_pos",
    "joint_vel",
    "body_names",
    "body_pos_w",
    "body_quat_w",
    "body_lin_vel_w",
    "body_ang_vel_w",
    "contact",
    "meta",
)
_ARRAY_FIELDS = REQUIRED_FIELDS[2:4] + REQUIRED_FIELDS[5:10]


class MotionFormatError(ValueError):
    """A motion file or array is malformed; the message names the file and the field."""


class JointLimitWarning(UserWarning):
    """A clip's joint angles leave the robot's joint range."""


@dataclass
class MotionClip:
    """One reference motion (see the module docstring for fields and units)."""

    fps: float
    joint_names: tuple[str, ...]
    joint_pos: np.ndarray
    joint_vel: np.ndarray
    body_names: tuple[str, ...]
    body_pos_w: np.ndarray
    body_quat_w: np.ndarray
    body_lin_vel_w: np.ndarray
    body_ang_vel_w: np.ndarray
    contact: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def num_frames(self) -> int:
        return int(self.joint_pos.shape[0])

    @property
    def dt(self) -> float:
        return 1.0 / self.fps

    @property
    def duration(self) -> float:
        """Time of the last frame (s): ``(T - 1) / fps``."""
        return (self.num_frames - 1) / self.fps

    @property
    def root_pos_w(self) -> np.ndarray:
        return self.body_pos_w[:, 0]

    @property
    def root_quat_w(self) -> np.ndarray:
        return self.body_quat_w[:, 0]


# ------------------------------------------------------------------------------ construction
def contact_labels(
    foot_min_z: np.ndarray, contact_vel_w: np.ndarray, contact_height: float, contact_speed: float
) -> np.ndarray:
    """``(T, 2)`` float 0/1: foot low (``foot_min_z < contact_height``) AND slow (``|v| < speed``,
    ``v`` the contact point's velocity)."""
    low = foot_min_z < contact_height
    slow = np.linalg.norm(contact_vel_w, axis=-1) < contact_speed
    return (low & slow).astype(np.float64)


def contact_schedule(
    clip: MotionClip, contact_height: float = DEFAULT_CONTACT_HEIGHT, contact_speed: float | None = None
) -> np.ndarray:
    """``(T, 2)`` float 0/1 contact labels of a clip, recomputed from its root pose and joint angles
    (MuJoCo FK): a foot is in contact where the lowest point of its collision box is below
    ``contact_height`` and, if ``contact_speed`` is given, its contact point's speed is below it. The
    fixed contact schedule (FCS) of the paper is height only: "the reference motion has a foot
    height below 0.007 m" (Fig. 4 caption); the clip's own ``contact`` field also asks for a slow
    sole (``DEFAULT_CONTACT_SPEED``)."""
    fk = forward_kinematics(clip.root_pos_w, clip.root_quat_w, np.asarray(clip.joint_pos, dtype=np.float64))
    speed = np.inf if contact_speed is None else float(contact_speed)
    vel = contact_point_velocity(fk.foot_corners_w, 1.0 / clip.fps)
    return contact_labels(fk.foot_min_z, vel, contact_height, speed)


def reorder_joints(
    joint_pos: np.ndarray,
    src_names: tuple[str, ...] | list[str],
    dst_names: tuple[str, ...] = JOINT_NAMES,
    source: str = "joint_pos",
) -> np.ndarray:
    """Columns of ``joint_pos (T, len(src_names))`` rearranged into ``dst_names`` order, by name."""
    src = [str(s) for s in src_names]
    if joint_pos.ndim != 2 or joint_pos.shape[1] != len(src):
        raise MotionFormatError(
            f"{source}: joint_pos shape {joint_pos.shape} does not match {len(src)} joint names"
        )
    dupes = sorted({s for s in src if src.count(s) > 1})
    unknown = [s for s in src if s not in dst_names]
    missing = [d for d in dst_names if d not in src]
    if dupes or unknown or missing:
        raise MotionFormatError(
            f"{source}: joint names do not match the robot: unknown {unknown}, missing {missing}, "
            f"duplicated {dupes}"
        )
    return joint_pos[:, [src.index(d) for d in dst_names]]


def normalize_root_quats(q: np.ndarray, source: str, tol: float = 1e-2) -> np.ndarray:
    """``q / |q|`` per frame; a norm off by more than ``tol`` is an error (wrong layout or units?)."""
    norm = np.linalg.norm(q, axis=-1)
    bad = np.flatnonzero(~(np.abs(norm - 1.0) <= tol))
    if bad.size:
        raise MotionFormatError(f"{source}: root_quat frame {bad[0]} has norm {norm[bad[0]]:.4f}, expected 1")
    return q / norm[:, None]


def clip_from_trajectory(
    root_pos: np.ndarray,
    root_quat_wxyz: np.ndarray,
    joint_pos: np.ndarray,
    fps: float,
    joint_names: tuple[str, ...] | list[str] = JOINT_NAMES,
    meta: dict[str, Any] | None = None,
    contact_height: float = DEFAULT_CONTACT_HEIGHT,
    contact_speed: float = DEFAULT_CONTACT_SPEED,
) -> MotionClip:
    """Build a clip from the root trajectory and joint angles (any joint order, mapped by name).

    FK by MuJoCo (:func:`forward_kinematics`); ``joint_vel``/``body_lin_vel_w`` by central
    differences of the positions (one-sided at the ends), ``body_ang_vel_w`` by the matching
    quaternion differences (world frame); contact labels by :func:`contact_labels`.
    Root quaternions are normalised; a norm off by more than 1 % is an error (wrong layout?).
    """
    fps = _check_fps(fps, "clip_from_trajectory")
    root_pos = np.asarray(root_pos, dtype=np.float64)
    root_quat = np.asarray(root_quat_wxyz, dtype=np.float64)
    joint_pos = np.asarray(joint_pos, dtype=np.float64)
    T = joint_pos.shape[0] if joint_pos.ndim == 2 else -1
    if T < 2 or root_pos.shape != (T, 3) or root_quat.shape != (T, 4):
        raise MotionFormatError(
            f"clip_from_trajectory: need T >= 2 frames with root_pos (T,3), root_quat (T,4), "
            f"joint_pos (T,n); got {root_pos.shape}, {root_quat.shape}, {joint_pos.shape}"
        )
    for name, arr in (("root_pos", root_pos), ("root_quat", root_quat), ("joint_pos", joint_pos)):
        _check_finite(arr, name, "clip_from_trajectory")
    root_quat = normalize_root_quats(root_quat, "clip_from_trajectory")
    joint_pos = reorder_joints(joint_pos, tuple(joint_names), JOINT_NAMES, "clip_from_trajectory")
    dt = 1.0 / fps
    fk = forward_kinematics(root_pos, root_quat, joint_pos)
    contact_vel = contact_point_velocity(fk.foot_corners_w, dt)
    info = dict(meta or {})
    info.setdefault("contact_height", float(contact_height))
    info.setdefault("contact_speed", float(contact_speed))
    info.setdefault("contact_rule",
                    "foot-box lowest z < contact_height and contact-point speed < contact_speed")
    clip = MotionClip(
        fps=fps,
        joint_names=JOINT_NAMES,
        joint_pos=joint_pos,
        joint_vel=finite_diff(joint_pos, dt),
        body_names=BODY_NAMES,
        body_pos_w=fk.body_pos_w,
        body_quat_w=fk.body_quat_w,
        body_lin_vel_w=finite_diff(fk.body_pos_w, dt),
        body_ang_vel_w=angular_velocity_w(fk.body_quat_w, dt),
        contact=contact_labels(fk.foot_min_z, contact_vel, contact_height, contact_speed),
        meta=info,
    )
    validate_clip(clip, "clip_from_trajectory")
    return clip


# ------------------------------------------------------------------------------- validation
def _check_fps(fps: Any, source: str) -> float:
    arr = np.asarray(fps, dtype=np.float64).reshape(-1)
    if arr.size != 1 or not np.isfinite(arr[0]) or arr[0] <= 0.0:
        raise MotionFormatError(f"{source}: field 'fps' must be one finite number > 0, got {fps!r}")
    return float(arr[0])


def _check_finite(arr: np.ndarray, name: str, source: str) -> None:
    bad = ~np.isfinite(arr.reshape(arr.shape[0], -1)) if arr.ndim else ~np.isfinite(arr)
    if np.any(bad):
        row = int(np.flatnonzero(bad.any(axis=-1))[0]) if arr.ndim else 0
        raise MotionFormatError(f"{source}: field '{name}' has a non-finite value (NaN/inf) at frame {row}")


def validate_clip(clip: MotionClip, source: str = "<clip>") -> None:
    """Raise :class:`MotionFormatError` on any inconsistency (names, shapes, NaN, fps, quats)."""
    _check_fps(clip.fps, source)
    if tuple(clip.joint_names) != JOINT_NAMES:
        raise MotionFormatError(f"{source}: joint_names are not the robot's order (use reorder_joints)")
    if tuple(clip.body_names) != BODY_NAMES:
        raise MotionFormatError(f"{source}: body_names are not the robot's BODY_NAMES order")
    T, n, nb = clip.joint_pos.shape[0] if clip.joint_pos.ndim else 0, len(JOINT_NAMES), len(BODY_NAMES)
    expected = {
        "joint_pos": (T, n),
        "joint_vel": (T, n),
        "body_pos_w": (T, nb, 3),
        "body_quat_w": (T, nb, 4),
        "body_lin_vel_w": (T, nb, 3),
        "body_ang_vel_w": (T, nb, 3),
        "contact": (T, 2),
    }
    if T < 2:
        raise MotionFormatError(
            f"{source}: field 'joint_pos' needs at least 2 frames, shape {clip.joint_pos.shape}"
        )
    for name, shape in expected.items():
        arr = getattr(clip, name)
        if not isinstance(arr, np.ndarray) or arr.shape != shape:
            got = getattr(arr, "shape", type(arr).__name__)
            raise MotionFormatError(f"{source}: field '{name}' has shape {got}, expected {shape}")
        if not np.issubdtype(arr.dtype, np.floating):
            raise MotionFormatError(f"{source}: field '{name}' has dtype {arr.dtype}, expected float")
        _check_finite(arr, name, source)
    norm = np.linalg.norm(clip.body_quat_w, axis=-1)
    bad = np.argwhere(np.abs(norm - 1.0) > QUAT_NORM_TOL)
    if bad.size:
        t, b = bad[0]
        raise MotionFormatError(
            f"{source}: field 'body_quat_w' frame {t} body {BODY_NAMES[b]} has norm {norm[t, b]:.5f}, "
            "expected 1"
        )
    if not np.all((clip.contact == 0.0) | (clip.contact == 1.0)):
        raise MotionFormatError(f"{source}: field 'contact' must hold only 0.0 / 1.0")
    try:
        json.dumps(clip.meta)
    except (TypeError, ValueError) as e:
        raise MotionFormatError(f"{source}: field 'meta' is not JSON-serialisable: {e}") from e


def check_joint_limits(clip: MotionClip, tol: float = 1e-6) -> dict[str, tuple[float, int]]:
    """Joints leaving the robot's range: ``{name: (max violation in rad, frame of the max)}``."""
    rng = joint_ranges()
    over = np.maximum(clip.joint_pos - rng[:, 1], rng[:, 0] - clip.joint_pos)  # > 0 outside
    out: dict[str, tuple[float, int]] = {}
    for j, name in enumerate(JOINT_NAMES):
        t = int(np.argmax(over[:, j]))
        if over[t, j] > tol:
            out[name] = (float(over[t, j]), t)
    return out


# ------------------------------------------------------------------------------------ npz I/O
def save_clip(clip: MotionClip, path: str | Path, precision: str = "float64") -> Path:
    """Validate and write ``clip`` to ``path`` atomically (temp file in the same folder + rename).

    ``precision="float32"`` stores the arrays as float32 (half the size, mjlab's dtype; the
    built-in library uses it); ``load_clip`` always returns float64.
    """
    if precision not in ("float32", "float64"):
        raise ValueError(f"save_clip: precision must be 'float32' or 'float64', got {precision!r}")
    path = Path(path)
    validate_clip(clip, str(path))
    arrays: dict[str, np.ndarray] = {
        "fps": np.array(float(clip.fps)),
        "joint_names": np.array(list(clip.joint_names), dtype=str),
        "body_names": np.array(list(clip.body_names), dtype=str),
        "meta": np.array(json.dumps(clip.meta)),
    }
    for name in _ARRAY_FIELDS:
        arrays[name] = np.ascontiguousarray(getattr(clip, name), dtype=precision)
    return atomic_savez(path, arrays)


def atomic_savez(path: Path, arrays: dict[str, np.ndarray]) -> Path:
    """``np.savez_compressed`` to a temporary file in ``path``'s folder, fsync, then rename onto
    ``path``: a failed write leaves nothing behind."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            umask = os.umask(0)
            os.umask(umask)
            os.fchmod(f.fileno(), 0o666 & ~umask)  # mkstemp creates 0600; use the usual permissions
            np.savez_compressed(f, **arrays)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _read_npz(path: Path) -> dict[str, np.ndarray]:
    """Every array of an npz (no pickles); unreadable/truncated files raise naming the file."""
    if not path.is_file():
        raise FileNotFoundError(f"{path}: motion file not found")
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError, KeyError) as e:
        raise MotionFormatError(f"{path}: not a readable npz file (truncated or corrupt?): {e}") from e


def load_clip(path: str | Path, check_limits: bool = True) -> MotionClip:
    """Read and validate a clip; joints and bodies are mapped by name into the robot's order."""
    path = Path(path)
    z = _read_npz(path)
    missing = [k for k in REQUIRED_FIELDS if k not in z]
    if missing:
        raise MotionFormatError(f"{path}: missing field(s) {missing}")
    src = str(path)
    fps = _check_fps(z["fps"], src)
    try:
        meta = json.loads(str(z["meta"]))
    except json.JSONDecodeError as e:
        raise MotionFormatError(f"{path}: field 'meta' is not a JSON string: {e}") from e
    if not isinstance(meta, dict):
        raise MotionFormatError(f"{path}: field 'meta' must be a JSON object, got {type(meta).__name__}")
    jn = tuple(str(s) for s in np.asarray(z["joint_names"]).reshape(-1))
    bn = [str(s) for s in np.asarray(z["body_names"]).reshape(-1)]
    arrays = {k: np.asarray(z[k], dtype=np.float64) for k in _ARRAY_FIELDS}
    for k in ("joint_pos", "joint_vel"):
        arrays[k] = reorder_joints(arrays[k], jn, JOINT_NAMES, f"{path}: field '{k}'")
    unknown = [b for b in bn if b not in BODY_NAMES]
    absent = [b for b in BODY_NAMES if b not in bn]
    if unknown or absent or len(bn) != len(BODY_NAMES):
        raise MotionFormatError(f"{path}: field 'body_names' unknown {unknown}, missing {absent}")
    order = [bn.index(b) for b in BODY_NAMES]
    for k in ("body_pos_w", "body_quat_w", "body_lin_vel_w", "body_ang_vel_w"):
        if arrays[k].ndim != 3 or arrays[k].shape[1] != len(bn):
            raise MotionFormatError(
                f"{path}: field '{k}' has shape {arrays[k].shape}, expected (T, {len(bn)}, .)"
            )
        arrays[k] = arrays[k][:, order]
    clip = MotionClip(fps=fps, joint_names=JOINT_NAMES, body_names=BODY_NAMES, meta=meta, **arrays)
    validate_clip(clip, src)
    if check_limits:
        bad = check_joint_limits(clip)
        if bad:
            desc = ", ".join(f"{k} by {v:.4f} rad at frame {t}" for k, (v, t) in bad.items())
            warnings.warn(f"{path}: joint limits exceeded: {desc}", JointLimitWarning, stacklevel=2)
    return clip


def with_meta(clip: MotionClip, **extra: Any) -> MotionClip:
    """A copy of ``clip`` whose ``meta`` is updated with ``extra``."""
    return replace(clip, meta={**clip.meta, **extra})
