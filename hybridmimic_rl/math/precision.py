"""cuBLAS fp32 matmul precision as a context: TF32 tensor cores for the networks, IEEE for the env.

torch >= 2.9 has ``torch.backends.cuda.matmul.fp32_precision`` ("tf32" / "ieee"); earlier
versions ``allow_tf32``. The setting is host-side state read when a matmul is launched (or
captured into a CUDA graph), so a block that sets it costs no device work.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator


@contextlib.contextmanager
def fp32_matmul_precision(tf32: bool) -> Iterator[None]:
    """cuBLAS fp32 matmuls as TF32 (``tf32``) or IEEE fp32 inside the block, the previous setting after."""
    import torch

    m = torch.backends.cuda.matmul
    if hasattr(m, "fp32_precision"):
        name, value = "fp32_precision", "tf32" if tf32 else "ieee"
    else:
        name, value = "allow_tf32", tf32
    old = getattr(m, name)
    setattr(m, name, value)
    try:
        yield
    finally:
        setattr(m, name, old)


def tf32_matmul(enabled: bool) -> contextlib.AbstractContextManager:
    """TF32 matmuls inside the block when ``enabled``; otherwise the setting is left as it is."""
    return fp32_matmul_precision(True) if enabled else contextlib.nullcontext()
