"""The centroidal controller's inputs and outputs as typed values (paper Sec. III-A, eqs. 4-12).

Every implementation (``centroidal_torch``, ``CentroidalWarp``, ``centroidal_np``) takes a
:class:`ControllerState` (the robot model terms of one tick), a :class:`ControllerCommand`
(what the policy asked for) and optionally a :class:`ControllerNoise` (Table III's HybridMimic-
input randomisation), and returns / writes a :class:`ControllerOutput`. Fields are torch tensors
with a leading env dimension ``N`` (batched implementations) or numpy arrays without it
(``centroidal_np``, one robot). ``SHAPES`` gives each field's per-env shape (``nv = 6 + n``
velocity dofs, ``n`` actuated joints); :mod:`~hybridmimic_rl.control.validate` checks them.
Frames: world frame throughout; ``F_i = [F_i,lin; F_i,ang]`` with ``i = 0`` the left foot.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, ClassVar

from robots.t1.constants import NUM_DOF, NUM_JOINTS

NV, NU = NUM_DOF, NUM_JOINTS


class _Fields:
    """``from_dict`` / ``as_dict`` shared by the value types below."""

    SHAPES: ClassVar[dict[str, tuple[int, ...]]]

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]):
        """The fields of ``cls`` taken from a mapping that may hold others too (missing optional
        fields are None; a missing required one is a KeyError naming it)."""
        kw = {}
        for f in dataclasses.fields(cls):
            if f.name in d:
                kw[f.name] = d[f.name]
            elif f.default is dataclasses.MISSING:
                raise KeyError(f"{cls.__name__}: missing {f.name!r} (have {sorted(d)})")
        return cls(**kw)

    def as_dict(self) -> dict[str, Any]:
        """``{field: value}`` (the same objects, no copies)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


@dataclasses.dataclass
class ControllerState(_Fields):
    """The model terms of one controller tick, read from the simulator (or a robot model)."""

    J: Any  # (2, 6, nv) sole-site Jacobians [jacp; jacr] of both feet
    H: Any  # (nv,) bias force (gravity + velocity products); B^dagger H = H[6:] in eq. 7
    r: Any  # (2, 3) sole site - whole-body CoM (the lever arms of eq. 4)
    m: Any  # () total mass
    I_c: Any  # (3, 3) composite inertia about the CoM
    xdot: Any  # (6,) [CoM linear velocity; base angular velocity]

    SHAPES: ClassVar[dict[str, tuple[int, ...]]] = {
        "J": (2, 6, NV), "H": (NV,), "r": (2, 3), "m": (), "I_c": (3, 3), "xdot": (6,),
    }  # fmt: skip


@dataclasses.dataclass
class ControllerCommand(_Fields):
    """What the policy commands (once per policy step): eq. 10's ``xdot_cmd``, eq. 11's ``u_ref``
    and contact state ``w``; ``q_cmd`` is the PD target of eq. 6 (the QP does not read it)."""

    u_ref: Any  # (n,) reference torque
    w: Any  # (2,) contact state logits, D_i = e^{-w_i} diag(K_lin I3, K_ang I3)
    xdot_cmd: Any  # (6,) commanded centroidal velocity
    q_cmd: Any = None  # (n,) joint position targets

    SHAPES: ClassVar[dict[str, tuple[int, ...]]] = {
        "u_ref": (NU,), "w": (2,), "xdot_cmd": (6,), "q_cmd": (NU,),
    }  # fmt: skip


@dataclasses.dataclass
class ControllerNoise(_Fields):
    """Table III's HybridMimic-input randomisation (the controller's model only): ``m``, ``I_c``
    and both feet's ``J`` times ``mass_scale`` / ``inertia_scale`` / ``jac_scale`` (one scalar per
    env keeps ``I_c`` symmetric positive definite), ``r_offset`` added to the lever arms."""

    mass_scale: Any  # ()
    inertia_scale: Any  # ()
    jac_scale: Any  # ()
    r_offset: Any  # (2, 3)

    SHAPES: ClassVar[dict[str, tuple[int, ...]]] = {
        "mass_scale": (), "inertia_scale": (), "jac_scale": (), "r_offset": (2, 3),
    }  # fmt: skip

    @classmethod
    def identity(cls, num_envs: int, device) -> ControllerNoise:
        """No randomisation (torch tensors on ``device``; persistent buffers to resample in place)."""
        import torch

        z = torch.zeros(num_envs, device=device)
        return cls(z + 1.0, z + 1.0, z + 1.0, torch.zeros(num_envs, 2, 3, device=device))


@dataclasses.dataclass
class ControllerOutput(_Fields):
    """What one tick computes: ``F*`` (eq. 12), ``u_FF`` (eq. 7) clipped to the torque limits and
    before clipping, and ``xddot_cmd`` (eq. 10)."""

    F_star: Any  # (2, 6) contact wrenches [F_lin; F_ang] per foot
    u_ff: Any  # (n,) clipped to +-tau_limit
    u_ff_raw: Any  # (n,) before clipping (the torque-limit reward reads it)
    xddot_cmd: Any  # (6,)

    SHAPES: ClassVar[dict[str, tuple[int, ...]]] = {
        "F_star": (2, 6), "u_ff": (NU,), "u_ff_raw": (NU,), "xddot_cmd": (6,),
    }  # fmt: skip
