"""Shape checks and NaN detection for the centroidal controller inputs (torch or numpy).

Shape checks only read metadata (no device sync) and are run by every implementation.
``check_inputs`` reads values (one host sync): use it outside hot paths, e.g. in ``env.check()``.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .types import ControllerCommand, ControllerNoise, ControllerState

# Per-env shapes (leading N omitted) of every controller input, by field name (control/types.py).
INPUT_SHAPES: dict[str, tuple[int, ...]] = {
    **ControllerState.SHAPES, **ControllerCommand.SHAPES, **ControllerNoise.SHAPES,
}  # fmt: skip


def check_shapes(where: str, tensors: Mapping[str, object], N: int | None = None) -> int:
    """Check ``tensors[name].shape == (N, *INPUT_SHAPES[name])``; skip ``None`` entries.

    ``N`` defaults to the leading dimension of the first tensor. Returns N. Raises ValueError
    naming the tensor, its shape and the expected one.
    """
    for name, t in tensors.items():
        if t is None:
            continue
        shape = tuple(t.shape)
        if N is None:
            if len(shape) == 0:
                raise ValueError(f"{where}: {name} has shape (), expected (N, *{INPUT_SHAPES[name]})")
            N = shape[0]
        expected = (N, *INPUT_SHAPES[name])
        if shape != expected:
            raise ValueError(f"{where}: {name} has shape {shape}, expected {expected} (N={N})")
    if N is None:
        raise ValueError(f"{where}: no input tensors given")
    return N


def check_same_kind(where: str, tensors: Mapping[str, object]) -> None:
    """All torch inputs must share dtype and device (no silent casts)."""
    ref_name, ref = None, None
    for name, t in tensors.items():
        if t is None:
            continue
        if ref is None:
            ref_name, ref = name, t
            continue
        if t.dtype != ref.dtype or getattr(t, "device", None) != getattr(ref, "device", None):
            raise ValueError(
                f"{where}: {name} is {t.dtype} on {getattr(t, 'device', 'cpu')} but {ref_name} is "
                f"{ref.dtype} on {getattr(ref, 'device', 'cpu')}; pass all inputs with one dtype/device"
            )


def nonfinite_env_ids(tensors: Mapping[str, object]) -> dict[str, np.ndarray]:
    """Per input name, the env ids (rows) holding a NaN or Inf. Empty dict if all finite."""
    bad: dict[str, np.ndarray] = {}
    for name, t in tensors.items():
        if t is None:
            continue
        if hasattr(t, "detach"):  # torch
            import torch

            flat = t.detach().reshape(t.shape[0], -1)
            ids = torch.nonzero(~torch.isfinite(flat).all(dim=1)).reshape(-1).cpu().numpy()
        else:
            arr = np.asarray(t)
            ids = np.nonzero(~np.isfinite(arr.reshape(arr.shape[0], -1)).all(axis=1))[0]
        if ids.size:
            bad[name] = ids
    return bad


def check_inputs(raise_error: bool = True, **tensors) -> np.ndarray:
    """Detect NaN/Inf in controller inputs (batched, leading dim = env).

    Returns the sorted unique env ids with a non-finite value in any input; with
    ``raise_error=True`` (default) raises ValueError listing, per tensor, the offending env ids.
    Shapes are checked too (names must be keys of ``INPUT_SHAPES``).
    """
    unknown = set(tensors) - set(INPUT_SHAPES)
    if unknown:
        raise ValueError(
            f"check_inputs: unknown input names {sorted(unknown)}; known: {sorted(INPUT_SHAPES)}"
        )
    check_shapes("check_inputs", tensors)
    bad = nonfinite_env_ids(tensors)
    ids = np.unique(np.concatenate(list(bad.values()))) if bad else np.zeros(0, dtype=np.int64)
    if bad and raise_error:
        detail = "; ".join(f"{k}: envs {v.tolist()[:20]}" for k, v in bad.items())
        raise ValueError(f"check_inputs: non-finite controller inputs in envs {ids.tolist()[:20]} ({detail})")
    return ids
