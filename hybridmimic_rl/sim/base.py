"""Common pieces of the physics backends: errors, model loading, index tables, the protocol.

Both backends (``mjc``: MuJoCo C, ``warp``: mujoco_warp) expose the interface of
``docs/INTERFACES.md`` (section ``hybridmimic_rl/sim``).  Substep order in both::

    [hook(backend) -> step2 -> (contact outputs on the last substep) -> step1 -> controller inputs]

``step1`` (kinematics, collision, qM, qfrc_bias) for the *current* state is run at the end of
every substep and by ``reset``, so after ``reset`` / ``step`` every view is fresh and the hook of
the next substep reads controller inputs of the state it acts on; repeated substeps are exactly
MuJoCo's ``mj_step = mj_step1 + mj_step2`` with the hook between the two halves.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Protocol, runtime_checkable

import mujoco
import numpy as np
import torch

from robots.t1 import constants as C


class SimOverflowError(RuntimeError):
    """Contact or constraint buffers of the simulator overflowed (results would be wrong)."""


SubstepHook = Callable[[object], None]


def load_mj_model(model_path: str | Path) -> mujoco.MjModel:
    """Load an MJCF file; errors name the path (missing file, not a file, parse/compile error)."""
    path = Path(model_path)
    if not path.exists():
        raise FileNotFoundError(f"sim: model file not found: {path}")
    if not path.is_file():
        raise ValueError(f"sim: model path is not a file: {path}")
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except ValueError as err:  # mujoco raises ValueError on XML parse / compile errors
        raise ValueError(f"sim: cannot load MJCF model {path}: {err}") from err


def apply_solver_caps(m: mujoco.MjModel, iterations: int | None, ls_iterations: int | None) -> None:
    """Override the model's constraint-solver caps (``opt.iterations`` / ``opt.ls_iterations``;
    None keeps the MJCF's values); errors name the option."""
    for name, value in (("iterations", iterations), ("ls_iterations", ls_iterations)):
        if value is None:
            continue
        if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 1:
            raise ValueError(f"sim: {name} must be a positive int or None, got {value!r}")
        setattr(m.opt, name, int(value))


def check_nworld(nworld: int) -> int:
    if not isinstance(nworld, (int, np.integer)) or isinstance(nworld, bool) or nworld <= 0:
        raise ValueError(f"sim: nworld must be a positive int, got {nworld!r}")
    return int(nworld)


@dataclass(frozen=True)
class ModelIndex:
    """Ids the backends need, looked up by name (errors name the missing element)."""

    nq: int
    nv: int
    nu: int
    nb: int  # bodies without the world
    root_body: int  # MuJoCo id of the free-floating root body (Trunk)
    foot_sites: tuple[int, int]
    foot_bodies: tuple[int, int]
    floor_geom: int
    geom_body: np.ndarray  # (ngeom,) body id of each geom
    foot_geoms: tuple[np.ndarray, np.ndarray]  # geom ids belonging to each foot body


def _id(m: mujoco.MjModel, objtype: mujoco.mjtObj, name: str, what: str) -> int:
    i = mujoco.mj_name2id(m, objtype, name)
    if i < 0:
        raise ValueError(f"sim: model has no {what} named {name!r}")
    return int(i)


def build_index(m: mujoco.MjModel) -> ModelIndex:
    """Look up the robot's ids and check the layout the contract assumes (free root, nb bodies)."""
    root = _id(m, mujoco.mjtObj.mjOBJ_BODY, C.ANCHOR_BODY, "body")
    if m.body_jntnum[root] < 1 or m.jnt_type[m.body_jntadr[root]] != mujoco.mjtJoint.mjJNT_FREE:
        raise ValueError(f"sim: root body {C.ANCHOR_BODY!r} has no free joint")
    for k, name in enumerate(C.BODY_NAMES):
        if _id(m, mujoco.mjtObj.mjOBJ_BODY, name, "body") != k + 1:
            raise ValueError(f"sim: body {name!r} is not at MuJoCo body id {k + 1} (constants.BODY_NAMES)")
    if m.nbody - 1 != len(C.BODY_NAMES):
        raise ValueError(f"sim: model has {m.nbody - 1} bodies, constants.BODY_NAMES has {len(C.BODY_NAMES)}")
    sites = tuple(_id(m, mujoco.mjtObj.mjOBJ_SITE, s, "site") for s in C.FOOT_SITES)
    fbodies = tuple(_id(m, mujoco.mjtObj.mjOBJ_BODY, b, "body") for b in C.FOOT_BODIES)
    floor = _id(m, mujoco.mjtObj.mjOBJ_GEOM, C.FLOOR_GEOM, "geom")
    geom_body = np.asarray(m.geom_bodyid, dtype=np.int64).copy()
    foot_geoms = tuple(np.flatnonzero(geom_body == b) for b in fbodies)
    return ModelIndex(
        nq=m.nq, nv=m.nv, nu=m.nu, nb=m.nbody - 1, root_body=root, foot_sites=sites,  # type: ignore[arg-type]
        foot_bodies=fbodies, floor_geom=floor, geom_body=geom_body, foot_geoms=foot_geoms,  # type: ignore[arg-type]
    )


def as_env_ids(env_ids, nworld: int) -> np.ndarray:
    """Env ids as a numpy int64 array, range-checked."""
    ids = env_ids.detach().cpu().numpy() if isinstance(env_ids, torch.Tensor) else np.asarray(env_ids)
    ids = ids.astype(np.int64).reshape(-1)
    if ids.size and (ids.min() < 0 or ids.max() >= nworld):
        raise IndexError(f"sim: env_ids out of range [0, {nworld}): {ids.tolist()}")
    return ids


def check_masked_state(backend, mask, qpos, qvel) -> None:
    """Metadata checks of ``reset_masked`` arguments (no value is read: no host sync)."""
    N, dev = backend.nworld, backend.device
    for name, x, shape, dtype in (
        ("mask", mask, (N,), torch.bool),
        ("qpos", qpos, (N, backend.idx.nq), torch.float32),
        ("qvel", qvel, (N, backend.idx.nv), torch.float32),
    ):
        if not isinstance(x, torch.Tensor):
            raise TypeError(f"sim: reset_masked {name} must be a torch.Tensor, got {type(x).__name__}")
        if tuple(x.shape) != shape or x.dtype != dtype or x.device != dev:
            raise ValueError(
                f"sim: reset_masked {name} must be {dtype} {shape} on {dev}, "
                f"got {x.dtype} {tuple(x.shape)} on {x.device}"
            )


def as_array(x, shape: tuple[int, ...], name: str) -> np.ndarray:
    """A float64 numpy copy of ``x`` with an exact shape check (error names the field)."""
    a = x.detach().cpu().double().numpy() if isinstance(x, torch.Tensor) else np.asarray(x, dtype=np.float64)
    if a.shape != shape:
        raise ValueError(f"sim: {name} must have shape {shape}, got {tuple(a.shape)}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"sim: {name} contains non-finite values")
    return a


def composite_inertia(
    mass: np.ndarray, xipos: np.ndarray, ximat: np.ndarray, inertia: np.ndarray, com: np.ndarray
) -> np.ndarray:
    """I_c = sum_b R_b diag(I_b) R_b^T + m_b (|d_b|^2 1 - d_b d_b^T), d_b = xipos_b - com.

    Shapes: mass (..., nb), xipos (..., nb, 3), ximat (..., nb, 3, 3), inertia (..., nb, 3),
    com (..., 3) -> (..., 3, 3).  The composite rigid-body inertia of the SRB model (paper III-A).
    """
    rot = np.einsum("...ij,...j,...kj->...ik", ximat, inertia, ximat)
    d = xipos - com[..., None, :]
    dd = np.einsum("...i,...i->...", d, d)
    eye = np.eye(3)
    steiner = mass[..., None, None] * (dd[..., None, None] * eye - d[..., :, None] * d[..., None, :])
    return (rot + steiner).sum(axis=-3)


@runtime_checkable
class SimBackend(Protocol):
    """The batched physics interface of docs/INTERFACES.md (torch float32 on ``device``)."""

    nworld: int
    device: torch.device
    mj_model: mujoco.MjModel
    qpos: torch.Tensor
    qvel: torch.Tensor
    ctrl: torch.Tensor
    body_pos_w: torch.Tensor
    body_quat_w: torch.Tensor
    body_lin_vel_w: torch.Tensor
    body_ang_vel_w: torch.Tensor
    time: torch.Tensor
    qfrc_bias: torch.Tensor
    foot_jac: torch.Tensor
    foot_pos: torch.Tensor
    com_pos: torch.Tensor
    com_vel: torch.Tensor
    base_ang_vel_w: torch.Tensor
    total_mass: torch.Tensor
    inertia_com: torch.Tensor
    foot_wrench: torch.Tensor
    foot_normal_force: torch.Tensor
    body_contact_force: torch.Tensor
    default_body_mass: torch.Tensor
    default_body_com: torch.Tensor

    def reset(self, env_ids, qpos, qvel) -> None: ...
    def set_ctrl(self, u) -> None: ...
    def set_substep_hook(self, fn: SubstepHook | None) -> None: ...
    def step(self, nsubsteps: int = 1) -> None: ...
    def check(self) -> torch.Tensor: ...
    def set_body_mass(self, env_ids, mass) -> None: ...
    def set_body_com(self, env_ids, ipos) -> None: ...
    def set_foot_friction(self, env_ids, mu) -> None: ...


def options_from_dict(cls: type, cfg: dict):
    """``cls(**cfg)`` for a backend's options dataclass; unknown keys are an error naming them."""
    names = {f.name for f in fields(cls)}
    bad = sorted(set(cfg) - names)
    if bad:
        raise TypeError(f"sim: unknown option(s) {bad} for {cls.__name__}; known: {sorted(names)}")
    return cls(**cfg)
