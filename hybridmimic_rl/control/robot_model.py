"""Simulator-free robot model for deployment: the centroidal controller's model terms from the MJCF
and the measured state (joint encoders, IMU orientation, estimated base velocity), batched in torch.

Terms (paper Sec. II, numbering of hybridmimic.tex): the sole-site Jacobians ``J_i`` and the bias
force ``H`` of the full-order dynamics (eq. 1) that enter ``u_FF = -B^+ sum_i J_i^T F_i* + B^+ H``
(eq. 8); total mass ``m``, composite inertia ``I_c`` about the CoM and lever arms ``r_i`` of the
SRB model (eqs. 2-5); the centroidal velocity ``xdot`` of ``xddot_cmd = K_vel (xdot_cmd - xdot)``
(eq. 10).  Conventions are MuJoCo's and the backends' (``hybridmimic_rl/sim``,
``control.controller_inputs_mjc``):

* generalized velocity ``v = [v_base (world frame, Trunk origin), omega_base (Trunk frame), qd]``
  (nv = 6 + 23): MuJoCo's ``qvel`` with its free joint;
* ``J_i`` (2, 6, nv) = ``[jacp; jacr]`` of the sole sites, world frame (``mj_jacSite``);
* ``H`` (nv,) = ``qfrc_bias`` (gravity + velocity products; armature/passive forces are not in it);
* ``r_i = p_sole_i - p_CoM`` and ``I_c`` in world axes, ``xdot = [CoM velocity; R_base omega_base]``.

Method: pytorch-kinematics computes the forward kinematics of the tree rooted at the Trunk (one pass
over all frames); the rest is computed in Trunk axes and rotated to the world at the end.  With the
rotational dofs d (3 base rotations, 23 hinges), axes ``z_d``, anchors ``a_d``, the ancestor mask
``A[k, d]`` (dof d moves body k) and spatial velocities at the Trunk origin ``omega_k = sum_d A z_d
v_d``, ``nu_k = sum_d A (a_d x z_d) v_d`` (the base linear velocity drops out of every difference):

* Jacobian column of a point p on body k: ``A[k, d] [z_d x (p - a_d); z_d]``;
* bias accelerations (qacc = 0): ``zdot_d = omega_b(d) x z_d``, ``adot_d = nu_b(d) + omega_b(d) x a_d``,
  ``omegadot_k = sum_d A zdot_d v_d``, ``nudot_k = sum_d A (adot_d x z_d + a_d x zdot_d) v_d``, CoM
  acceleration ``alpha_k = nudot_k + omegadot_k x c_k + omega_k x (nu_k + omega_k x c_k)``;
* ``H = sum_k J_{c,k}^T m_k (alpha_k - g) + J_{r,k}^T (I_k omegadot_k + omega_k x I_k omega_k)``: the
  Newton-Euler bias with qacc = 0 as a sum over the links' CoM Jacobians (``v = 0``: exactly the
  gravity term ``-sum_k m_k J_{c,k}^T g``), evaluated per dof as
  ``H_d = z_d . sum_{k in sub(d)} [(c_k - a_d) x f_k + tau_k]``, ``H_lin = R_base sum_k f_k``.

pytorch-kinematics 0.10.0 quirks (MuJoCo 4.0.0) and workarounds (details: docs/ROBOT.md):

1. ``build_chain_from_mjcf`` takes MJCF text, not a path: the file is read here.
2. Its ``JOINT_TYPE_MAP[joint.type[0]]`` raises ``KeyError: np.int32(3)`` for every hinge (enum
   keys hash like ints but differ from numpy ints): int keys during the call only
   (``mock.patch.dict(..., clear=True)``; without ``clear`` the enum keys stay).
3. No free joint (same lookup): the chain is rooted at the Trunk and the base composed here.
4. The root link keeps the Trunk's MJCF ``pos`` (z = 0.665) as offset: removed, then a new
   ``Chain`` is built (a Chain pre-multiplies offsets at construction; later edits do nothing).
5. Offsets/axes are parsed in float32 whatever ``Chain.to(dtype)`` says (2e-8 m errors): re-read
   in float64 from the compiled MjModel by frame name before the chain is built.
6. A hinge ``pos`` becomes ``translate(pos) R(q)`` with no translation back, and ``ref`` is ignored:
   nonzero joint ``pos``/``ref`` is rejected (T1 has none).
7. No inertials: masses, CoM offsets, inertias come from the MjModel (``body_mass/ipos/iquat/inertia``).
8. Jacobians only for ``SerialChain`` (own FK each, chain-root frame, no floating base): the tree
   Jacobian is formed here from one ``forward_kinematics_tensor`` pass (``forward_kinematics``
   would build a ``Transform3d`` per frame).
9. Frame indices are breadth-first, joint parameters depth-first: both mapped by name.
10. ``get_frame_indices`` is ``lru_cache``d (device of the first call): called after ``to(device)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from unittest import mock

import mujoco
import numpy as np
import pytorch_kinematics as pk
import torch

from robots.t1.constants import ANCHOR_BODY, FOOT_SITES, JOINT_NAMES, T1_XML

from .types import ControllerState

_Array = torch.Tensor | np.ndarray


@dataclass
class RobotModelTerms:
    """Model terms of a batch of B robots, named as the sim backends' views (world frame)."""

    foot_jac: torch.Tensor  # (B, 2, 6, nv) [jacp; jacr] of the sole sites, MuJoCo qvel columns
    foot_pos: torch.Tensor  # (B, 2, 3) sole-site positions
    com_pos: torch.Tensor  # (B, 3) whole-body CoM
    com_vel: torch.Tensor  # (B, 3) CoM velocity
    base_ang_vel_w: torch.Tensor  # (B, 3) Trunk angular velocity
    total_mass: torch.Tensor  # (B,)
    inertia_com: torch.Tensor  # (B, 3, 3) composite inertia about the CoM
    qfrc_bias: torch.Tensor  # (B, nv) H = C(q, v) v + g(q) (gravity only if coriolis=False)


def _quat_form() -> np.ndarray:
    """(16, 10) map from the outer product q q^T (wxyz) to [n^2 R (row-major), n^2], n = |q|."""
    M = np.zeros((4, 4, 10))
    sq = {0: (1, 1, -1, -1), 4: (1, -1, 1, -1), 8: (1, -1, -1, 1), 9: (1, 1, 1, 1)}  # w2 x2 y2 z2
    for col, signs in sq.items():
        for i, sgn in enumerate(signs):
            M[i, i, col] = sgn
    off = {1: ((1, 2, 1), (0, 3, -1)), 2: ((1, 3, 1), (0, 2, 1)), 3: ((1, 2, 1), (0, 3, 1)),
           5: ((2, 3, 1), (0, 1, -1)), 6: ((1, 3, 1), (0, 2, -1)), 7: ((2, 3, 1), (0, 1, 1))}  # fmt: skip
    for col, terms in off.items():  # 2 (a b +- c d): both (a, b) and (b, a) of the symmetric q q^T
        for i, j, sgn in terms:
            M[i, j, col] += sgn
            M[j, i, col] += sgn
    return M.reshape(16, 10)


_QUAT_FORM = _quat_form()


def _cross(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    return torch.linalg.cross(a, b, dim=-1)


def _parse_chain(xml: str, mj: mujoco.MjModel, root: str) -> pk.Chain:
    """pytorch-kinematics chain rooted at ``root`` with float64 offsets (quirks 1-6 above)."""
    types = {int(mujoco.mjtJoint.mjJNT_HINGE): "revolute", int(mujoco.mjtJoint.mjJNT_SLIDE): "prismatic"}
    with mock.patch.dict(pk.mjcf.JOINT_TYPE_MAP, types, clear=True):
        chain = pk.build_chain_from_mjcf(xml, body=root)
    f64 = dict(dtype=torch.float64)
    for name in chain.get_frame_names(exclude_fixed=False):
        frame = chain.find_frame(name)
        b = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_BODY, name)
        s = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_SITE, name)
        if name == root:
            frame.link.offset = None  # quirk 4: FK relative to the root body
        elif b >= 0:
            frame.link.offset = pk.Transform3d(rot=mj.body_quat[b], pos=mj.body_pos[b], **f64)
        elif s >= 0:
            frame.link.offset = pk.Transform3d(rot=mj.site_quat[s], pos=mj.site_pos[s], **f64)
        else:
            raise ValueError(f"robot_model: chain frame {name!r} is neither a body nor a site of the MJCF")
        if frame.joint.joint_type != "fixed":
            j = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, frame.joint.name)
            if np.any(mj.jnt_pos[j] != 0.0) or mj.qpos0[mj.jnt_qposadr[j]] != 0.0:  # quirk 6
                raise ValueError(
                    f"robot_model: joint {frame.joint.name!r} has pos {mj.jnt_pos[j]} / ref "
                    f"{mj.qpos0[mj.jnt_qposadr[j]]}; pytorch-kinematics 0.10 models neither an anchor "
                    "away from the body origin nor a reference angle"
                )
            if frame.joint.joint_type != "revolute":
                raise ValueError(f"robot_model: joint {frame.joint.name!r} is not a hinge")
            frame.joint.offset = None
            frame.joint.axis = torch.tensor(mj.jnt_axis[j], **f64)
            frame.joint.axis = frame.joint.axis / frame.joint.axis.norm()
    return pk.Chain(chain.find_frame(root), dtype=torch.float64)


class KinematicRobotModel:
    """Controller model terms from a kinematic model (pytorch-kinematics) + MJCF inertials.

    ``dtype``/``device``: torch float32 (typical use, CPU for one robot, GPU for many) or float64
    (validation).  ``coriolis=False`` drops the velocity-product terms of H (gravity only).
    """

    def __init__(
        self,
        model_path: str | Path = T1_XML,
        dtype: torch.dtype = torch.float32,
        device: str | torch.device = "cpu",
        foot_sites: tuple[str, str] = FOOT_SITES,
        joint_names: tuple[str, ...] = JOINT_NAMES,
        root_body: str = ANCHOR_BODY,
        coriolis: bool = True,
    ) -> None:
        path = Path(model_path)
        if not path.is_file():
            raise FileNotFoundError(f"robot_model: MJCF file not found: {path}")
        if dtype not in (torch.float32, torch.float64):
            raise ValueError(f"robot_model: dtype must be torch.float32 or torch.float64, got {dtype}")
        xml = path.read_text()
        mj = mujoco.MjModel.from_xml_path(str(path))  # MJCF compiler only: no MjData, no simulation
        self.dtype, self.device, self.coriolis = dtype, torch.device(device), coriolis
        self.joint_names = tuple(joint_names)
        chain = _parse_chain(xml, mj, root_body)
        pk_joints = chain.get_joint_parameter_names()
        if sorted(pk_joints) != sorted(self.joint_names):
            raise ValueError(f"robot_model: MJCF hinges {pk_joints} differ from joint_names {joint_names}")
        self.chain = chain.to(dtype=dtype, device=self.device)
        dev = dict(dtype=dtype, device=self.device)
        idx = dict(dtype=torch.long, device=self.device)
        self._perm = torch.tensor([self.joint_names.index(n) for n in pk_joints], **idx)

        root = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_BODY, root_body)
        bodies = [b for b in range(1, mj.nbody) if mj.body_rootid[b] == root]
        if mj.jnt_type[mj.body_jntadr[root]] != mujoco.mjtJoint.mjJNT_FREE or len(bodies) != mj.nbody - 1:
            raise ValueError(f"robot_model: {root_body!r} must be the free-floating root of every body")
        names = [mj.body(b).name for b in bodies]
        frame_of = {n: i for i, n in enumerate(names)}
        self.body_names = tuple(names)
        body_frames = chain.get_frame_indices(*names)
        # dofs d: 3 base rotations (body 0 = root), then the hinges in joint_names order
        hinge_body = []
        for n in self.joint_names:
            frame = next(f for f in names if chain.find_frame(f).joint.name == n)
            hinge_body.append(frame_of[frame])
        self._dof_body = torch.tensor([0, 0, 0, *hinge_body], **idx)
        self._hinge_body = self._dof_body[3:]
        self._axis = torch.stack([chain.find_frame(names[k]).joint.axis for k in hinge_body]).to(**dev)
        self._axis = self._axis[:, None, :, None]  # (n, 1, 3, 1)
        # ancestor mask A[k, d] from pytorch-kinematics' tree (parents_indices: root..frame)
        anc = [set(int(i) for i in chain.parents_indices[int(f)]) for f in body_frames]
        A = torch.ones(len(names), 3 + len(hinge_body), **dev)
        for k in range(len(names)):
            for j, hb in enumerate(hinge_body):
                A[k, 3 + j] = float(int(body_frames[hb]) in anc[k])
        self._A = A
        self._state_layout = (
            ("q_joint", len(self.joint_names)), ("joint_vel", len(self.joint_names)), ("base_quat", 4),
            ("base_lin_vel", 3), ("base_ang_vel", 3), ("base_pos", 3),
        )  # fmt: skip
        site_ids = []
        for s in foot_sites:
            sid = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_SITE, s)
            if sid < 0:
                raise ValueError(f"robot_model: MJCF has no site named {s!r}")
            site_ids.append(sid)
        self.foot_sites = tuple(foot_sites)
        self._frames = chain.get_frame_indices(*names, *foot_sites).to(self.device)
        site_body = [frame_of[mj.body(mj.site_bodyid[s]).name] for s in site_ids]
        self._A_site = A[site_body][:, None, :, None, None]  # (2, 1, D, 1, 1)

        # inertials (quirk 7): per-body mass, CoM offset and inertia about the CoM in the body frame
        bm = mj.body_mass[bodies]
        R_i = np.zeros((len(bodies), 9))
        for k, b in enumerate(bodies):
            mujoco.mju_quat2Mat(R_i[k], mj.body_iquat[b])
        R_i = R_i.reshape(-1, 3, 3)
        I_body = np.einsum("kij,kj,klj->kil", R_i, mj.body_inertia[bodies], R_i)
        self.total_mass_value = float(bm.sum())
        self._mass = torch.tensor(bm, **dev)[:, None, None]  # (K, 1, 1)
        self._mass_col = torch.tensor(bm, **dev)[:, None]  # (K, 1)
        self._mass_w = torch.tensor(bm / bm.sum(), **dev)[None]  # (1, K)
        self._ipos = torch.tensor(mj.body_ipos[bodies], **dev)[:, None, :, None]
        self._I_body = torch.tensor(I_body, **dev)[:, None]
        self._quat_form = torch.tensor(_QUAT_FORM, **dev)
        self._gravity = torch.tensor(mj.opt.gravity, **dev)
        self._m_tot = torch.tensor([self.total_mass_value], **dev)
        self._eye3 = torch.eye(3, **dev)
        self.nv = 6 + len(self.joint_names)
        J_lin = torch.zeros(2, 6, 3, **dev)
        J_lin[:, :3] = torch.eye(3, **dev)
        self._J_base_lin = J_lin  # columns 0:3 of J (world-frame base velocity)

    # ------------------------------------------------------------------ inputs
    def _pack(self, state: dict[str, _Array | None]) -> torch.Tensor:
        """Stack the measured state into (B, 2n + 13): [q, qd, quat, v_lin, w_b, p_b] (shape checks)."""
        cols, B = [], None
        for name, n in self._state_layout:
            x = state[name]
            if x is None:  # base_pos: only shifts the absolute positions
                cols.append(torch.zeros(B or 1, n, dtype=self.dtype, device=self.device))
                continue
            t = torch.as_tensor(x, dtype=self.dtype, device=self.device)
            t = t.unsqueeze(0) if t.ndim == 1 else t
            if t.ndim != 2 or t.shape[1] != n or (B is not None and t.shape[0] != B):
                raise ValueError(
                    f"robot_model: {name} must have shape ({B if B is not None else 'B'}, {n}) or ({n},), "
                    f"got {tuple(torch.as_tensor(x).shape)}"
                )
            B = t.shape[0]
            cols.append(t)
        return torch.cat(cols, 1)

    # ------------------------------------------------------------------ the model terms
    def compute(
        self, q_joint: _Array, base_quat: _Array, base_lin_vel: _Array, base_ang_vel: _Array,
        joint_vel: _Array, base_pos: _Array | None = None, coriolis: bool | None = None,
    ) -> RobotModelTerms:  # fmt: skip
        """Model terms of B robots from measured state (shapes ``(B, n)`` or ``(n,)`` for B = 1).

        q_joint, joint_vel (B, 23): encoders in ``joint_names`` order; base_quat (B, 4): Trunk (IMU)
        orientation, wxyz, normalised here; base_lin_vel (B, 3): Trunk-origin velocity, world frame;
        base_ang_vel (B, 3): Trunk angular velocity in the Trunk frame (gyro, MuJoCo qvel[3:6]);
        base_pos (B, 3): Trunk position (only shifts foot_pos/com_pos; zeros if None).
        No value checks (no host sync on GPU; ``controller_inputs`` checks finiteness).  Runs under
        ``torch.inference_mode``: clone an output before modifying it in place.
        """
        state = dict(
            q_joint=q_joint, joint_vel=joint_vel, base_quat=base_quat, base_lin_vel=base_lin_vel,
            base_ang_vel=base_ang_vel, base_pos=base_pos,
        )  # fmt: skip
        with torch.inference_mode():
            return self._terms(self._pack(state), self.coriolis if coriolis is None else coriolis)

    def _terms(self, x: torch.Tensor, coriolis: bool) -> RobotModelTerms:
        """The maths of the module docstring on a packed state; node-major layout (nodes, B, 3)."""
        nj, K = len(self.joint_names), len(self.body_names)
        B, m, A = x.shape[0], self._mass, self._A
        q, qd, quat = x[:, :nj], x[:, nj : 2 * nj], x[:, 2 * nj : 2 * nj + 4]
        v_lin, w_b, p_b = x[:, 2 * nj + 4 : 2 * nj + 7], x[:, 2 * nj + 7 : 2 * nj + 10], x[:, 2 * nj + 10 :]
        y = (quat[:, :, None] * quat[:, None, :]).reshape(B, 16) @ self._quat_form  # quadratic forms
        Rb = (y[:, :9] / y[:, 9:]).view(B, 3, 3)  # base orientation (any quaternion norm)
        RbT = Rb.transpose(-1, -2)

        T = self.chain.forward_kinematics_tensor(q[:, self._perm])[self._frames]  # (K + 2, B, 4, 4)
        R, o, p_site = T[:K, :, :3, :3], T[:K, :, :3, 3], T[K:, :, :3, 3]  # Trunk frame
        c = o + (R @ self._ipos).squeeze(-1)  # link CoMs (K, B, 3)
        I_k = R @ self._I_body @ R.transpose(-1, -2)  # link inertias about their CoMs, Trunk axes
        z = torch.cat([self._eye3[:, None].expand(3, B, 3), (R[self._hinge_body] @ self._axis).squeeze(-1)])
        a = torch.cat([self._eye3[:, None].expand(3, B, 3) * 0.0, o[self._hinge_body]])  # (D, B, 3)
        v = torch.cat([w_b.T, qd.T])[..., None]  # (D, B, 1) velocities of the rotational dofs
        D = z.shape[0]

        # sole-site Jacobians [z x (p - a); z] (Trunk axes), rotated to the world (eqs. 1, 8)
        G = torch.stack([_cross(z[None], p_site[:, None] - a), z.expand(2, D, B, 3)], 1) * self._A_site
        G = (G[..., None, :] @ RbT).squeeze(-2)  # (2 sites, 2, D, B, 3)
        Jrot = G.permute(3, 0, 1, 4, 2).reshape(B, 2, 6, D)
        foot_jac = torch.cat([self._J_base_lin.expand(B, 2, 6, 3), Jrot], -1)

        # spatial velocities [omega_k, nu_k] referred to the Trunk origin (base linear velocity aside)
        vz = z * v
        on = (A @ torch.cat([vz, _cross(a, vz)], -1).view(D, B * 6)).view(K, B, 6)
        omega, nu = on[..., :3], on[..., 3:]
        cdot = nu + _cross(omega, c)
        g_b = (self._gravity @ Rb)[None]  # gravity in Trunk axes (1, B, 3)
        if coriolis:
            onb = on[self._dof_body]  # [omega; nu] of each dof's body
            ob_x = _cross(onb[..., :3].repeat(2, 1, 1), torch.cat([z, a]))
            zdot, adot = ob_x[:D], onb[..., 3:] + ob_x[D:]
            t = _cross(torch.stack([adot, a]), torch.stack([z, zdot])).sum(0)
            wn = (A @ (torch.cat([zdot, t], -1) * v).view(D, B * 6)).view(K, B, 6)  # [omegadot, nudot]
            acc = _cross(torch.cat([wn[..., :3], omega]), torch.cat([c, cdot]))
            f = m * (wn[..., 3:] + acc[:K] + acc[K:] - g_b)
            Iw = I_k @ torch.stack([wn[..., :3], omega], -1)  # (K, B, 3, 2)
            cr = _cross(torch.stack([omega, c]), torch.stack([Iw[..., 1], f]))
            n_k = Iw[..., 0] + cr[0] + cr[1]
        else:
            f = -m * g_b.expand(K, B, 3)
            n_k = _cross(c, f)
        FN = (A.T @ torch.cat([f, n_k], -1).view(K, B * 6)).view(D, B, 6)  # subtree force, moment
        H_rot = (z * (FN[..., 3:] - _cross(a, FN[..., :3]))).sum(-1).T

        com = (self._mass_w @ torch.cat([c, cdot], -1).view(K, B * 6)).view(B, 2, 3)  # CoM, its velocity
        d = (c - com[:, 0]).transpose(0, 1)  # (B, K, 3)
        S = (d * self._mass_col).transpose(-1, -2) @ d  # sum_k m_k d_k d_k^T
        I_c = I_k.sum(0) + S.diagonal(dim1=-2, dim2=-1).sum(-1)[:, None, None] * self._eye3 - S
        w = torch.cat([com, w_b[:, None], p_site.transpose(0, 1), f.sum(0)[:, None]], 1) @ RbT
        return RobotModelTerms(
            foot_jac=foot_jac,
            foot_pos=p_b[:, None] + w[:, 3:5],
            com_pos=p_b + w[:, 0],
            com_vel=v_lin + w[:, 1],
            base_ang_vel_w=w[:, 2],
            total_mass=self._m_tot.expand(B),
            inertia_com=Rb @ I_c @ RbT,
            qfrc_bias=torch.cat([w[:, 5], H_rot], 1),
        )

    # ------------------------------------------------------------------ controller inputs
    def controller_inputs_torch(self, *state: _Array, **kw) -> ControllerState:
        """The batched :class:`ControllerState` ``centroidal_torch`` takes; args of ``compute``."""
        t = self.compute(*state, **kw)
        with torch.inference_mode():
            return ControllerState(
                J=t.foot_jac,
                H=t.qfrc_bias,
                r=t.foot_pos - t.com_pos[:, None],
                m=t.total_mass,
                I_c=t.inertia_com,
                xdot=torch.cat([t.com_vel, t.base_ang_vel_w], 1),
            )

    def controller_inputs(
        self, q_joint: _Array, base_quat: _Array, base_lin_vel: _Array, base_ang_vel: _Array,
        joint_vel: _Array, base_pos: _Array | None = None,
    ) -> ControllerState:  # fmt: skip
        """One robot: the :class:`ControllerState` of ``controller_inputs_mjc`` (numpy float64) from
        measured state (1-D arguments, conventions of ``compute``), for ``centroidal_np``."""
        state = dict(
            q_joint=q_joint, joint_vel=joint_vel, base_quat=base_quat, base_lin_vel=base_lin_vel,
            base_ang_vel=base_ang_vel, base_pos=np.zeros(3) if base_pos is None else base_pos,
        )  # fmt: skip
        parts = []
        for name, n in self._state_layout:
            a = np.asarray(state[name], dtype=np.float64)
            if a.shape != (n,):
                raise ValueError(f"robot_model: {name} must have shape ({n},), got {a.shape}")
            if not np.all(np.isfinite(a)):
                raise ValueError(f"robot_model: {name} contains NaN/Inf: {a}")
            parts.append(a)
        x = torch.from_numpy(np.concatenate(parts)[None]).to(dtype=self.dtype, device=self.device)
        with torch.inference_mode():
            t = self._terms(x, self.coriolis)
            r = t.foot_pos - t.com_pos[:, None]
            xdot = torch.cat([t.com_vel, t.base_ang_vel_w], 1)
            parts = (t.foot_jac, t.qfrc_bias, r, t.inertia_com, xdot)
            flat = torch.cat([p.reshape(-1) for p in parts])
        out = flat.cpu().double().numpy()
        nv = self.nv
        J, rest = out[: 12 * nv].reshape(2, 6, nv), out[12 * nv :]
        return ControllerState(J=J, H=rest[:nv], r=rest[nv : nv + 6].reshape(2, 3), m=self.total_mass_value,
                               I_c=rest[nv + 6 : nv + 15].reshape(3, 3), xdot=rest[nv + 15 :])  # fmt: skip


def state_from_qpos_qvel(qpos: _Array, qvel: _Array) -> dict[str, _Array]:
    """The measured-state arguments of ``KinematicRobotModel.compute`` from MuJoCo qpos/qvel
    (``(..., 30)``/``(..., 29)``): what encoders, IMU and a base-velocity estimator report."""
    return dict(
        q_joint=qpos[..., 7:], base_quat=qpos[..., 3:7], base_lin_vel=qvel[..., :3],
        base_ang_vel=qvel[..., 3:6], joint_vel=qvel[..., 6:], base_pos=qpos[..., :3],
    )  # fmt: skip
