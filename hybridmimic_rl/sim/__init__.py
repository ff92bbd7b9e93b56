"""hybridmimic_rl.sim — batched physics backends behind one torch interface (docs/INTERFACES.md).

``make_backend("mjc" | "warp", nworld, device, model_path, **cfg)``; ``SimOverflowError``.
"""

from __future__ import annotations

from pathlib import Path

from hybridmimic_rl.sim.base import SimBackend, SimOverflowError, check_nworld, load_mj_model
from robots.t1.constants import T1_XML

BACKENDS = ("warp", "mjc")

__all__ = ["BACKENDS", "SimBackend", "SimOverflowError", "load_mj_model", "make_backend"]


def make_backend(name: str, nworld: int, device: str = "cpu", model_path: str | Path = T1_XML, **cfg):
    """Build a physics backend: ``"mjc"`` (MuJoCo C loop) or ``"warp"`` (mujoco_warp)."""
    check_nworld(nworld)
    if name == "mjc":
        from hybridmimic_rl.sim.mjc import MjcBackend

        return MjcBackend(nworld, device=device, model_path=model_path, **cfg)
    if name == "warp":
        from hybridmimic_rl.sim.warp_backend import WarpBackend

        return WarpBackend(nworld, device=device, model_path=model_path, **cfg)
    raise ValueError(f"sim: unknown backend {name!r}; choose one of {BACKENDS}")
