"""Data-parallel training setup (issue 8): torchrun env vars, device per rank, nccl or gloo.

rsl-rl 5.5.1's ``OnPolicyRunner._configure_multi_gpu`` reads ``WORLD_SIZE`` / ``RANK`` /
``LOCAL_RANK`` and always initialises ``nccl`` on ``cuda:LOCAL_RANK``.  Our runner replaces that
method with :func:`init_distributed`, which accepts ``gloo`` (CPU, tests) as well; everything
after it (parameter broadcast, gradient all-reduce in buckets, KL/learning-rate broadcast,
normaliser all-reduce) is rsl-rl's own code and works with either backend.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import torch
import torch.distributed as dist


@dataclass(frozen=True)
class DistInfo:
    world_size: int
    rank: int
    local_rank: int

    @property
    def enabled(self) -> bool:
        return self.world_size > 1

    @property
    def is_main(self) -> bool:
        return self.rank == 0


def dist_info_from_env() -> DistInfo:
    """World size / ranks from torchrun's env vars (1 / 0 / 0 when absent); validated."""
    try:
        ws = int(os.getenv("WORLD_SIZE", "1"))
        rank = int(os.getenv("RANK", "0"))
        local = int(os.getenv("LOCAL_RANK", "0"))
    except ValueError as e:
        raise ValueError(f"distributed: WORLD_SIZE/RANK/LOCAL_RANK must be integers: {e}") from e
    if ws < 1 or not 0 <= rank < ws or not 0 <= local < ws:
        raise ValueError(f"distributed: invalid WORLD_SIZE={ws} RANK={rank} LOCAL_RANK={local}")
    return DistInfo(ws, rank, local)


def rank_device(requested: str, info: DistInfo) -> str:
    """The device a rank trains on: ``cuda:LOCAL_RANK`` for any cuda request, else ``cpu``."""
    if requested.startswith("cuda"):
        if not torch.cuda.is_available():
            raise RuntimeError(f"device={requested!r} requested but CUDA is not available")
        if info.enabled and info.local_rank >= torch.cuda.device_count():
            raise RuntimeError(
                f"LOCAL_RANK={info.local_rank} but only {torch.cuda.device_count()} CUDA devices are visible"
            )
        return f"cuda:{info.local_rank}" if info.enabled else requested
    if requested != "cpu":
        raise ValueError(f"device must be 'cpu' or 'cuda[:i]', got {requested!r}")
    return "cpu"


def default_backend(device: str) -> str:
    return "nccl" if device.startswith("cuda") else "gloo"


def init_distributed(info: DistInfo, device: str, backend: str | None = None) -> None:
    """Initialise the process group (once). NVLink multicast stays off (NCCL_NVLS_ENABLE=0)."""
    if not info.enabled or dist.is_initialized():
        return
    backend = backend or default_backend(device)
    if backend not in ("nccl", "gloo"):
        raise ValueError(f"dist_backend must be 'nccl' or 'gloo', got {backend!r}")
    if backend == "nccl" and not device.startswith("cuda"):
        raise ValueError("dist_backend=nccl needs device=cuda; use dist_backend=gloo on CPU")
    os.environ.setdefault("NCCL_NVLS_ENABLE", "0")
    if device.startswith("cuda"):
        torch.cuda.set_device(info.local_rank)
    dist.init_process_group(backend=backend, rank=info.rank, world_size=info.world_size)


def shutdown_distributed() -> None:
    if dist.is_initialized():
        dist.destroy_process_group()
