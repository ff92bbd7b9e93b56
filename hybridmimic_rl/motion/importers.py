"""Motion importers: BeyondMimic/LAFAN CSV, GMR pickle/npz, mjlab npz and our npz -> MotionClip.

Joint order is always mapped by name (:func:`~hybridmimic_rl.motion.clip.reorder_joints`); every
import is resampled to the policy rate (50 Hz by default, :mod:`.resample`) and rebuilt with MuJoCo
FK, so velocities and contact labels are consistent with our T1 model.

* CSV (BeyondMimic / LAFAN retargets): no header, one frame per row,
  ``x, y, z, qx, qy, qz, qw, q_1 .. q_n`` (root position, root quaternion **xyzw**, joints in the
  given ``joint_names`` order, default ``JOINT_NAMES``); fps given (default 30).
* GMR (``.pkl`` or ``.npz``): ``fps``, ``root_pos (T,3)``, ``root_rot (T,4) xyzw``,
  ``dof_pos (T,n)``, optional ``joint_names``/``dof_names``. Pickles are read with
  :class:`RestrictedUnpickler`: only numpy-array reconstruction is admitted, so a crafted pickle
  raises :class:`UnsafePickleError` instead of running code.
* mjlab npz (``fps, joint_pos, body_pos_w, body_quat_w, ...``, root = body 0): the root pose and
  joints are taken, everything else is recomputed.  Our npz (with ``joint_names`` and
  ``body_names`` and ``meta``) is read by :func:`load_clip` and resampled only if its fps differs.

Library module (it imports no CLI module). The command line is :mod:`.importers_cli`:
``python -m hybridmimic_rl.motion.importers_cli in.csv out.npz --fps 30 [--joint-names f]``.
"""

from __future__ import annotations

import json
import pickle
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hybridmimic_rl.math.quat_np import xyzw_to_wxyz
from robots.t1.constants import JOINT_NAMES

from .clip import (
    DEFAULT_CONTACT_HEIGHT,
    DEFAULT_CONTACT_SPEED,
    MotionClip,
    MotionFormatError,
    _check_fps,
    _read_npz,
    clip_from_trajectory,
    load_clip,
    save_clip,
)
from .resample import POLICY_FPS, resample_clip, resample_trajectory

CSV_DEFAULT_FPS = 30.0


class UnsafePickleError(pickle.UnpicklingError):
    """A pickle asked for a global outside the numpy-array allow-list."""


@dataclass
class Trajectory:
    """Raw imported motion: root pose (wxyz), joint angles in ``joint_names`` order, fps."""

    root_pos: np.ndarray
    root_quat_wxyz: np.ndarray
    joint_pos: np.ndarray
    fps: float
    joint_names: tuple[str, ...]
    meta: dict[str, Any] = field(default_factory=dict)


# ------------------------------------------------------------------------------ safe pickles
_SAFE_GLOBALS: dict[tuple[str, str], Any] = {
    ("numpy", "ndarray"): np.ndarray,
    ("numpy", "dtype"): np.dtype,
    ("_codecs", "encode"): __import__("codecs").encode,  # numpy protocol-2 byte payloads
}
for _mod in ("numpy.core", "numpy._core"):
    _SAFE_GLOBALS[(f"{_mod}.multiarray", "_reconstruct")] = np._core.multiarray._reconstruct
    _SAFE_GLOBALS[(f"{_mod}.multiarray", "scalar")] = np._core.multiarray.scalar
    _SAFE_GLOBALS[(f"{_mod}.numeric", "_frombuffer")] = np._core.numeric._frombuffer
for _name in (
    "dict",
    "list",
    "tuple",
    "set",
    "frozenset",
    "bytearray",
    "bytes",
    "str",
    "int",
    "float",
    "complex",
    "bool",
):
    _SAFE_GLOBALS[("builtins", _name)] = getattr(__import__("builtins"), _name)


class RestrictedUnpickler(pickle.Unpickler):
    """Unpickler admitting only numpy arrays/dtypes/scalars and builtin containers."""

    def find_class(self, module: str, name: str) -> Any:
        try:
            return _SAFE_GLOBALS[(module, name)]
        except KeyError:
            raise UnsafePickleError(f"pickle global {module}.{name} is not allowed") from None


def safe_pickle_load(path: str | Path) -> Any:
    """Load a pickle with :class:`RestrictedUnpickler`; errors name the file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: motion file not found")
    with open(path, "rb") as f:
        try:
            return RestrictedUnpickler(f).load()
        except UnsafePickleError as e:
            raise UnsafePickleError(f"{path}: refused to unpickle: {e}") from None
        except (pickle.UnpicklingError, EOFError, ValueError, TypeError, AttributeError, IndexError) as e:
            raise MotionFormatError(f"{path}: not a readable pickle (truncated or corrupt?): {e}") from e


# --------------------------------------------------------------------------------- readers
def read_joint_names(path: str | Path) -> tuple[str, ...]:
    """Joint names from a text file: one per line, or comma/whitespace separated."""
    text = Path(path).read_text()
    names = tuple(t for t in text.replace(",", " ").split() if t)
    if not names:
        raise MotionFormatError(f"{path}: no joint names found")
    return names


def read_csv(
    path: str | Path, joint_names: tuple[str, ...] = JOINT_NAMES, fps: float = CSV_DEFAULT_FPS
) -> Trajectory:
    """BeyondMimic/LAFAN CSV: rows ``x y z qx qy qz qw joints...``; errors name file and line."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: motion file not found")
    fps = _check_fps(fps, str(path))
    ncol = 7 + len(joint_names)
    rows: list[list[float]] = []
    with open(path) as f:
        for lineno, line in enumerate(f, start=1):
            if not line.strip():
                continue
            cells = line.replace(",", " ").split()
            if len(cells) != ncol:
                raise MotionFormatError(
                    f"{path}: line {lineno} has {len(cells)} columns, expected {ncol} "
                    f"(7 root + {len(joint_names)} joints)"
                )
            try:
                vals = [float(c) for c in cells]
            except ValueError as e:
                raise MotionFormatError(f"{path}: line {lineno}: {e}") from None
            if not np.all(np.isfinite(vals)):
                col = int(np.flatnonzero(~np.isfinite(vals))[0])
                raise MotionFormatError(
                    f"{path}: line {lineno} column {col + 1} is not finite ({cells[col]})"
                )
            rows.append(vals)
    if len(rows) < 2:
        raise MotionFormatError(f"{path}: needs at least 2 frames, found {len(rows)}")
    a = np.array(rows)
    return Trajectory(
        a[:, :3],
        xyzw_to_wxyz(a[:, 3:7]),
        a[:, 7:],
        float(fps),
        tuple(joint_names),
        {"source": str(path), "source_format": "csv", "source_fps": float(fps)},
    )


def _field(d: dict[str, Any], key: str, path: Path, ndim: int, width: int | None = None) -> np.ndarray:
    if key not in d:
        raise MotionFormatError(f"{path}: missing field '{key}'")
    try:
        arr = np.asarray(d[key], dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise MotionFormatError(f"{path}: field '{key}' is not numeric: {e}") from None
    if arr.ndim != ndim or (width is not None and arr.shape[-1] != width):
        raise MotionFormatError(f"{path}: field '{key}' has shape {arr.shape}, expected (T, {width or 'n'})")
    bad = ~np.isfinite(arr.reshape(arr.shape[0], -1)).all(axis=1) if ndim else ~np.isfinite(arr[None])
    if bad.any():
        raise MotionFormatError(
            f"{path}: field '{key}' has a non-finite value at frame {np.flatnonzero(bad)[0]}"
        )
    return arr


def _fps(d: dict[str, Any], path: Path) -> float:
    if "fps" not in d:
        raise MotionFormatError(f"{path}: missing field 'fps'")
    try:
        return _check_fps(d["fps"], str(path))
    except (TypeError, ValueError) as e:
        raise MotionFormatError(f"{path}: field 'fps' is invalid: {e}") from None


def _names(d: dict[str, Any], keys: tuple[str, ...], given: tuple[str, ...] | None, path: Path, n: int):
    for k in keys:
        if k in d and given is None:
            given = tuple(str(s) for s in np.asarray(d[k]).reshape(-1))
    names = JOINT_NAMES if given is None else tuple(given)
    if len(names) != n:
        raise MotionFormatError(f"{path}: {n} joint columns but {len(names)} joint names")
    return names


def read_gmr(path: str | Path, joint_names: tuple[str, ...] | None = None) -> Trajectory:
    """GMR output (``.pkl`` via the restricted unpickler, or ``.npz``): root_rot is xyzw."""
    path = Path(path)
    d = _read_npz(path) if path.suffix == ".npz" else safe_pickle_load(path)
    if not isinstance(d, dict):
        raise MotionFormatError(f"{path}: expected a dict of arrays, got {type(d).__name__}")
    fps = _fps(d, path)
    root_pos = _field(d, "root_pos", path, 2, 3)
    root_rot = _field(d, "root_rot", path, 2, 4)
    dof = _field(d, "dof_pos", path, 2)
    if not (root_pos.shape[0] == root_rot.shape[0] == dof.shape[0]):
        raise MotionFormatError(
            f"{path}: frame counts differ: root_pos {root_pos.shape}, root_rot {root_rot.shape}, "
            f"dof_pos {dof.shape}"
        )
    names = _names(d, ("joint_names", "dof_names"), joint_names, path, dof.shape[1])
    meta = {"source": str(path), "source_format": "gmr", "source_fps": fps}
    if "meta" in d:  # our compact clips (:mod:`.compact`) carry their provenance
        try:
            stored = json.loads(str(d["meta"]))
        except json.JSONDecodeError as e:
            raise MotionFormatError(f"{path}: field 'meta' is not a JSON string: {e}") from None
        if not isinstance(stored, dict):
            raise MotionFormatError(f"{path}: field 'meta' must be a JSON object")
        meta = {**stored, "loaded_from": str(path), "source_format": "compact"}
    return Trajectory(root_pos, xyzw_to_wxyz(root_rot), dof, fps, names, meta)


def read_mjlab_npz(path: str | Path, joint_names: tuple[str, ...] | None = None) -> Trajectory:
    """mjlab motion npz: root = body 0 of ``body_pos_w``/``body_quat_w`` (wxyz), ``joint_pos``."""
    path = Path(path)
    d = _read_npz(path)
    fps = _fps(d, path)
    jp = _field(d, "joint_pos", path, 2)
    bp = _field(d, "body_pos_w", path, 3, 3)
    bq = _field(d, "body_quat_w", path, 3, 4)
    names = _names(d, ("joint_names",), joint_names, path, jp.shape[1])
    return Trajectory(
        bp[:, 0],
        bq[:, 0],
        jp,
        fps,
        names,
        {"source": str(path), "source_format": "mjlab_npz", "source_fps": fps},
    )


# ---------------------------------------------------------------------------------- import
def detect_format(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix == ".csv":
        return "csv"
    if suffix in (".pkl", ".pickle"):
        return "gmr"
    if suffix == ".npz":
        keys = set(_read_npz(path))
        if {"joint_names", "body_names", "meta"} <= keys:
            return "npz"
        if {"root_pos", "root_rot", "dof_pos"} <= keys:
            return "gmr"
        if {"joint_pos", "body_pos_w", "body_quat_w"} <= keys:
            return "mjlab"
        raise MotionFormatError(f"{path}: npz fields {sorted(keys)} match no known motion format")
    raise MotionFormatError(f"{path}: unknown motion file extension '{suffix}' (csv, pkl, npz)")


def trajectory_to_clip(
    traj: Trajectory,
    fps_out: float = POLICY_FPS,
    contact_height: float = DEFAULT_CONTACT_HEIGHT,
    contact_speed: float = DEFAULT_CONTACT_SPEED,
) -> MotionClip:
    """Resample (linear / slerp) to ``fps_out`` and rebuild with FK; errors name the source file."""
    try:
        pos, quat, jp = resample_trajectory(
            traj.root_pos, traj.root_quat_wxyz, traj.joint_pos, traj.fps, fps_out
        )
        return clip_from_trajectory(
            pos,
            quat,
            jp,
            fps_out,
            traj.joint_names,
            meta=dict(traj.meta),
            contact_height=contact_height,
            contact_speed=contact_speed,
        )
    except MotionFormatError as e:
        src = traj.meta.get("loaded_from", traj.meta.get("source", "<trajectory>"))
        raise MotionFormatError(f"{src}: {e}") from e


def import_motion(
    path: str | Path,
    fmt: str | None = None,
    fps: float | None = None,
    joint_names: tuple[str, ...] | None = None,
    fps_out: float = POLICY_FPS,
    contact_height: float = DEFAULT_CONTACT_HEIGHT,
    contact_speed: float = DEFAULT_CONTACT_SPEED,
) -> MotionClip:
    """Read any supported motion file into a clip at ``fps_out``. ``fps`` applies to CSV only."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: motion file not found")
    fmt = fmt or detect_format(path)
    if fmt == "npz":
        clip = load_clip(path)
        if abs(clip.fps - fps_out) < 1e-9:
            return clip
        return resample_clip(clip, fps_out, contact_height=contact_height, contact_speed=contact_speed)
    if fmt == "csv":
        traj = read_csv(path, joint_names or JOINT_NAMES, CSV_DEFAULT_FPS if fps is None else fps)
    elif fmt == "gmr":
        traj = read_gmr(path, joint_names)
    elif fmt == "mjlab":
        traj = read_mjlab_npz(path, joint_names)
    else:
        raise ValueError(f"unknown motion format {fmt!r} (csv, gmr, mjlab, npz)")
    if fps is not None and fmt != "csv":
        raise ValueError(f"{path}: --fps applies to CSV only; {fmt} files carry their own fps")
    return trajectory_to_clip(traj, fps_out, contact_height, contact_speed)


def convert(src: str | Path, dst: str | Path, **kw: Any) -> MotionClip:
    """``import_motion(src, **kw)`` then :func:`save_clip` (nothing is written on failure)."""
    clip = import_motion(src, **kw)
    save_clip(clip, dst)
    return clip
