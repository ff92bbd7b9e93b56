"""Plain MuJoCo (C) backend: one MjModel + MjData per world, float64 inside, torch float32 views.

Used for tests, CPU runs and sim-to-sim evaluation.  Substep (see ``base``)::

    hook(backend) -> mj_step2 -> (contact outputs, last substep) -> mj_step1 -> controller inputs

Each world owns a copy of the MjModel so that domain randomisation (mass, CoM, friction) is per
world.  Controller inputs are computed with MuJoCo's own functions (``mj_jacSite``,
``mj_subtreeVel``) and the composite inertia from ``ximat``/``xipos``/``body_inertia``/``body_mass``.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import torch

from hybridmimic_rl.sim.base import (
    SimOverflowError,
    SubstepHook,
    apply_solver_caps,
    as_array,
    as_env_ids,
    build_index,
    check_masked_state,
    check_nworld,
    composite_inertia,
    load_mj_model,
    options_from_dict,
)
from robots.t1.constants import T1_XML

_OVERFLOW_WARNINGS = (mujoco.mjtWarning.mjWARN_CONTACTFULL, mujoco.mjtWarning.mjWARN_CNSTRFULL)
_BAD_STATE_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
)


@dataclass
class MjcCfg:
    """Options of the MuJoCo-C backend (unknown keys are rejected)."""

    iterations: int | None = None  # constraint-solver iteration cap (None: the MJCF's opt.iterations)
    ls_iterations: int | None = None  # line-search cap (None: the MJCF's opt.ls_iterations)


def _torch_device(device: str | torch.device) -> torch.device:
    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError) as err:
        raise ValueError(f"sim: unknown device {device!r}") from err
    if dev.type not in ("cpu", "cuda"):
        raise ValueError(f"sim: unsupported device {device!r} (use 'cpu' or 'cuda')")
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"sim: device {device!r} requested but torch has no CUDA")
    return dev


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis (np.cross's axis handling costs more than the product here)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0), axis=-1)


def subtree_mass(m: mujoco.MjModel, body_mass: np.ndarray) -> np.ndarray:
    """Subtree masses for given body masses (what mj_setConst stores in body_subtreemass)."""
    out = np.array(body_mass, dtype=np.float64)
    for b in range(m.nbody - 1, 0, -1):
        out[m.body_parentid[b]] += out[b]
    return out


def solver_capped(m: mujoco.MjModel, d: mujoco.MjData) -> bool:
    """Whether the last ``mj_step2``'s constraint solver stopped at ``opt.iterations`` without
    converging, in any island: mujoco_warp's ``OverflowType.ITERATIONS`` condition (its
    ``_solve_done``: neither the improvement nor the gradient of the last iteration, both scaled as
    MuJoCo C records them in ``d.solver``, fell below ``opt.tolerance``)."""
    tol = m.opt.tolerance
    for island in range(max(int(d.nisland), 1)):
        n = int(d.solver_niter[island])
        if n >= m.opt.iterations:
            last = d.solver[island * mujoco.mjNSOLVER + n - 1]
            if not (last.improvement < tol or last.gradient < tol):
                return True
    return False


class MjcBackend:
    """Batched interface over a Python loop of MuJoCo worlds (see docs/INTERFACES.md)."""

    name = "mjc"

    def __init__(self, nworld: int, device: str = "cpu", model_path: str | Path = T1_XML, **cfg):
        self.cfg = options_from_dict(MjcCfg, cfg)
        self.nworld = check_nworld(nworld)
        self.device = _torch_device(device)
        self.model_path = Path(model_path)
        self.mj_model = load_mj_model(self.model_path)
        apply_solver_caps(self.mj_model, self.cfg.iterations, self.cfg.ls_iterations)
        self.idx = build_index(self.mj_model)
        self.models = [copy.deepcopy(self.mj_model) for _ in range(self.nworld)]
        self.datas = [mujoco.MjData(m) for m in self.models]
        self._hook: SubstepHook | None = None
        self._stale = False
        self._warn_seen = np.zeros((self.nworld, len(_BAD_STATE_WARNINGS)), dtype=np.int64)
        self._alloc()
        for m, d in zip(self.models, self.datas, strict=True):
            mujoco.mj_resetDataKeyframe(m, d, 0) if m.nkey else mujoco.mj_resetData(m, d)
            mujoco.mj_step1(m, d)
        self._refresh_all()

    # ------------------------------------------------------------------ buffers
    def _alloc(self) -> None:
        N, ix = self.nworld, self.idx
        shapes = {
            "qpos": (N, ix.nq), "qvel": (N, ix.nv), "time": (N,),
            "body_pos_w": (N, ix.nb, 3), "body_quat_w": (N, ix.nb, 4),
            "body_lin_vel_w": (N, ix.nb, 3), "body_ang_vel_w": (N, ix.nb, 3),
            "qfrc_bias": (N, ix.nv), "foot_jac": (N, 2, 6, ix.nv), "foot_pos": (N, 2, 3),
            "com_pos": (N, 3), "com_vel": (N, 3), "base_ang_vel_w": (N, 3),
            "total_mass": (N,), "inertia_com": (N, 3, 3),
            "foot_wrench": (N, 2, 6), "foot_normal_force": (N, 2), "body_contact_force": (N, ix.nb),
        }
        self._np = {k: np.zeros(s) for k, s in shapes.items()}
        for k, s in shapes.items():
            setattr(self, k, torch.zeros(s, dtype=torch.float32, device=self.device))
        self.ctrl = torch.zeros((N, ix.nu), dtype=torch.float32, device=self.device)
        # substeps whose constraint solver stopped at ``opt.iterations`` (MuJoCo C reports no
        # line-search cap, so this backend has the one column; warp has ("iterations", "linesearch"))
        self.solver_cap_kinds = ("iterations",)
        self.solver_caps = torch.zeros((N, 1), dtype=torch.int32, device=self.device)
        m = self.mj_model
        self.default_body_mass = torch.tensor(m.body_mass[1:], dtype=torch.float32, device=self.device)
        self.default_body_com = torch.tensor(m.body_ipos[1:], dtype=torch.float32, device=self.device)
        nb = ix.nb
        self._raw = {
            "cvel": np.zeros((N, nb, 6)), "tree_com": np.zeros((N, nb, 3)), "xipos": np.zeros((N, nb, 3)),
            "ximat": np.zeros((N, nb, 3, 3)), "body_mass": np.tile(m.body_mass[1:], (N, 1)),
        }
        self._jacp = np.zeros((3, ix.nv))
        self._jacr = np.zeros((3, ix.nv))
        self._f6 = np.zeros(6)

    def _push(self, names) -> None:
        for k in names:
            getattr(self, k).copy_(torch.from_numpy(self._np[k]))

    # ------------------------------------------------------------------ per-world pieces
    def _controller_inputs(self, i: int) -> None:
        """Copy world i's step1 results into the stacked raw buffers (``_derive`` does the maths)."""
        m, d, ix, o, r = self.models[i], self.datas[i], self.idx, self._np, self._raw
        o["qpos"][i] = d.qpos
        o["qvel"][i] = d.qvel
        o["time"][i] = d.time
        o["qfrc_bias"][i] = d.qfrc_bias
        for k, sid in enumerate(ix.foot_sites):
            mujoco.mj_jacSite(m, d, self._jacp, self._jacr, sid)
            o["foot_jac"][i, k, :3] = self._jacp
            o["foot_jac"][i, k, 3:] = self._jacr
            o["foot_pos"][i, k] = d.site_xpos[sid]
        mujoco.mj_subtreeVel(m, d)
        o["com_pos"][i] = d.subtree_com[ix.root_body]
        o["com_vel"][i] = d.subtree_linvel[ix.root_body]
        r["cvel"][i] = d.cvel[1:]  # [omega; v at subtree_com of the tree root], world-aligned
        r["tree_com"][i] = d.subtree_com[m.body_rootid[1:]]
        r["xipos"][i] = d.xipos[1:]
        r["ximat"][i] = d.ximat[1:].reshape(-1, 3, 3)
        o["body_pos_w"][i] = d.xpos[1:]
        o["body_quat_w"][i] = d.xquat[1:]

    def _derive(self) -> None:
        """Body velocities, total mass and composite inertia of all worlds at once (vectorised)."""
        o, r = self._np, self._raw
        w = r["cvel"][..., :3]
        lever = o["body_pos_w"] - r["tree_com"]
        o["body_ang_vel_w"][:] = w
        o["body_lin_vel_w"][:] = r["cvel"][..., 3:] + _cross(w, lever)
        o["base_ang_vel_w"][:] = r["cvel"][:, self.idx.root_body - 1, :3]
        o["total_mass"][:] = r["body_mass"].sum(axis=-1)
        o["inertia_com"][:] = composite_inertia(
            r["body_mass"], r["xipos"], r["ximat"], self.mj_model.body_inertia[1:], o["com_pos"]
        )

    def _contact_outputs(self, i: int) -> None:
        """Sum each foot's floor contacts (world frame, torque about the sole site); |f_n| per body."""
        m, d, ix, o = self.models[i], self.datas[i], self.idx, self._np
        wrench = np.zeros((2, 6))
        per_body = np.zeros(ix.nb + 1)
        sole = [d.site_xpos[s] for s in ix.foot_sites]
        for c in range(d.ncon):
            con = d.contact[c]
            g1, g2 = int(con.geom[0]), int(con.geom[1])
            if ix.floor_geom not in (g1, g2) or con.efc_address < 0:
                continue
            other, sign = (g2, 1.0) if g1 == ix.floor_geom else (g1, -1.0)  # force acts on geom2
            mujoco.mj_contactForce(m, d, c, self._f6)
            frame = con.frame.reshape(3, 3)  # rows: normal, tangent1, tangent2
            force = sign * frame.T @ self._f6[:3]
            torque = sign * frame.T @ self._f6[3:]
            b = int(ix.geom_body[other])
            per_body[b] += abs(self._f6[0])
            for k, fb in enumerate(ix.foot_bodies):
                if b == fb:
                    wrench[k, :3] += force
                    wrench[k, 3:] += torque + np.cross(con.pos - sole[k], force)
        o["foot_wrench"][i] = wrench
        o["foot_normal_force"][i] = wrench[:, 2]
        o["body_contact_force"][i] = per_body[1:]

    _STATE = (
        "qpos", "qvel", "time", "body_pos_w", "body_quat_w", "body_lin_vel_w", "body_ang_vel_w",
        "qfrc_bias", "foot_jac", "foot_pos", "com_pos", "com_vel", "base_ang_vel_w", "total_mass",
        "inertia_com",
    )
    _CONTACT = ("foot_wrench", "foot_normal_force", "body_contact_force")

    def _refresh_all(self) -> None:
        for i in range(self.nworld):
            self._controller_inputs(i)
        self._derive()
        self._push(self._STATE)

    def _forward_all(self) -> None:
        for m, d in zip(self.models, self.datas, strict=True):
            mujoco.mj_step1(m, d)
        self._refresh_all()
        self._stale = False

    # ------------------------------------------------------------------ public API
    def reset(self, env_ids, qpos, qvel) -> None:
        """Set state of ``env_ids``, zero their ctrl and contact outputs, run step1 (kinematics)."""
        ids = as_env_ids(env_ids, self.nworld)
        q = as_array(qpos, (len(ids), self.idx.nq), "qpos")
        v = as_array(qvel, (len(ids), self.idx.nv), "qvel")
        for j, i in enumerate(ids):
            m, d = self.models[i], self.datas[i]
            mujoco.mj_resetData(m, d)
            d.qpos[:] = q[j]
            d.qvel[:] = v[j]
            mujoco.mj_step1(m, d)
            self._warn_seen[i] = [d.warning[w].number for w in _BAD_STATE_WARNINGS]
            self._controller_inputs(i)
            for k in self._CONTACT:
                self._np[k][i] = 0.0
        if self._stale:
            self._forward_all()
        else:
            self._derive()
        self._push(self._STATE + self._CONTACT)
        if len(ids):
            self.ctrl[torch.as_tensor(ids, device=self.device)] = 0.0

    def reset_masked(self, mask: torch.Tensor, qpos: torch.Tensor, qvel: torch.Tensor) -> None:
        """``reset`` of the worlds where ``mask (N,)`` is True with their rows of ``qpos (N, nq)`` /
        ``qvel (N, nv)`` (the warp backend's device-side API; on the cpu a mask costs nothing)."""
        check_masked_state(self, mask, qpos, qvel)
        ids = torch.nonzero(mask).flatten()
        if ids.numel():
            self.reset(ids, qpos[ids], qvel[ids])

    def set_ctrl(self, u) -> None:
        if tuple(u.shape) != tuple(self.ctrl.shape):
            raise ValueError(f"sim: ctrl must have shape {tuple(self.ctrl.shape)}, got {tuple(u.shape)}")
        self.ctrl.copy_(u)

    def set_substep_hook(self, fn: SubstepHook | None) -> None:
        if fn is not None and not callable(fn):
            raise TypeError(f"sim: substep hook must be callable, got {type(fn).__name__}")
        self._hook = fn

    def step(self, nsubsteps: int = 1) -> None:
        if not isinstance(nsubsteps, int) or nsubsteps < 1:
            raise ValueError(f"sim: nsubsteps must be a positive int, got {nsubsteps!r}")
        if self._stale:
            self._forward_all()
        for k in range(nsubsteps):
            if self._hook is not None:
                self._hook(self)
            u = self.ctrl.detach().to("cpu", torch.float64).numpy()
            capped = np.zeros(self.nworld, dtype=np.int32)
            for i, (m, d) in enumerate(zip(self.models, self.datas, strict=True)):
                d.ctrl[:] = u[i]
                mujoco.mj_step2(m, d)
                capped[i] = solver_capped(m, d)
                if k == nsubsteps - 1:
                    self._contact_outputs(i)
                mujoco.mj_step1(m, d)
            self._refresh_all()
            if capped.any():
                self.solver_caps[:, 0] += torch.from_numpy(capped).to(self.device)
        self._push(self._CONTACT)
        self._raise_on_overflow()

    def _raise_on_overflow(self) -> None:
        for i, d in enumerate(self.datas):
            for w in _OVERFLOW_WARNINGS:
                if d.warning[w].number > 0:
                    raise SimOverflowError(
                        f"sim(mjc): world {i}: {mujoco.mjtWarning(w).name} (contact/constraint arena full; "
                        f"ncon={d.ncon}, nefc={d.nefc}); enlarge <size memory> in {self.model_path}"
                    )

    def check(self) -> torch.Tensor:
        """Raise on buffer overflow; return ids of worlds with non-finite state or auto-resets."""
        self._raise_on_overflow()
        bad = []
        for i, d in enumerate(self.datas):
            counts = np.array([d.warning[w].number for w in _BAD_STATE_WARNINGS])
            if np.any(counts > self._warn_seen[i]) or not (
                np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))
            ):
                bad.append(i)
            self._warn_seen[i] = counts
        return torch.tensor(bad, dtype=torch.long, device=self.device)

    # ------------------------------------------------------------------ domain randomisation
    def set_body_mass(self, env_ids, mass) -> None:
        ids = as_env_ids(env_ids, self.nworld)
        a = as_array(mass, (len(ids), self.idx.nb), "mass")
        if np.any(a <= 0):
            raise ValueError("sim: body masses must be positive")
        for j, i in enumerate(ids):
            m = self.models[i]
            m.body_mass[1:] = a[j]
            self._raw["body_mass"][i] = a[j]
            m.body_subtreemass[:] = subtree_mass(m, m.body_mass)
        self._stale = True

    def set_body_com(self, env_ids, ipos) -> None:
        ids = as_env_ids(env_ids, self.nworld)
        a = as_array(ipos, (len(ids), self.idx.nb, 3), "ipos")
        for j, i in enumerate(ids):
            self.models[i].body_ipos[1:] = a[j]
        self._stale = True

    def set_foot_friction(self, env_ids, mu) -> None:
        """Sliding friction of the foot-floor contacts of each world.

        MuJoCo mixes geom frictions with max(), so the value is written to the foot geoms *and*
        the floor of that world: foot contacts then use exactly ``mu``; other bodies' floor
        contacts use max(their friction, mu).
        """
        ids = as_env_ids(env_ids, self.nworld)
        a = as_array(mu, (len(ids),), "mu")
        if np.any(a <= 0):
            raise ValueError("sim: friction must be positive")
        geoms = np.concatenate([*self.idx.foot_geoms, [self.idx.floor_geom]])
        for j, i in enumerate(ids):
            self.models[i].geom_friction[geoms, 0] = a[j]
        self._stale = True
