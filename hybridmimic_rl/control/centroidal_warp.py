"""``CentroidalWarp``: the HybridMimic centroidal controller (paper eqs. 4-12) as Warp kernels.

Persistent outputs (and default randomisation buffers) live in the object, so ``launch`` on fixed
input arrays can be captured in a CUDA graph (the env captures it inside the substep graph).
Kernels and the three layouts (``"fused"``: one thread per world; ``"split"`` / ``"split_rhs"``:
assemble / solve / torque kernels with many threads per world) are in ``warp_kernels``. Float32.
"""

from __future__ import annotations

import numpy as np
import torch
import warp as wp

from robots.t1.constants import NUM_DOF, NUM_JOINTS, NUM_QPOS

from . import warp_kernels as K
from .params import CentroidalParams
from .types import ControllerCommand, ControllerNoise, ControllerOutput, ControllerState
from .validate import check_shapes

NU = NUM_JOINTS
LAYOUTS = ("split", "split_rhs", "fused")


def _as_wp(name: str, x, shape: tuple[int, ...]) -> wp.array:
    """Zero-copy float32 warp view of a torch tensor or warp array, reshaped to ``shape``."""
    if isinstance(x, torch.Tensor):
        if x.dtype != torch.float32:
            raise ValueError(f"CentroidalWarp: {name} must be float32, got {x.dtype}")
        if not x.is_contiguous():
            raise ValueError(f"CentroidalWarp: {name} must be contiguous (a copy would break graph capture)")
        return wp.from_torch(x.reshape(shape))
    if isinstance(x, wp.array):
        if x.dtype != wp.float32:
            raise ValueError(f"CentroidalWarp: {name} must be wp.float32, got {x.dtype}")
        return x.reshape(shape) if tuple(x.shape) != shape else x
    raise TypeError(f"CentroidalWarp: {name} must be a torch.Tensor or wp.array, got {type(x).__name__}")


class CentroidalWarp:
    """Persistent buffers + the controller's kernel launches per tick (graph-capturable).

    ``launch`` takes the inputs of ``centroidal_torch`` (a :class:`ControllerState`, a
    :class:`ControllerCommand`, optionally a :class:`ControllerNoise`, whose fields are torch
    tensors, zero-copy, or wp.arrays; float32, contract shapes) and writes ``F_star``, ``u_ff``,
    ``u_ff_raw``, ``xddot_cmd``. With ``qpos, qvel, ctrl`` (and ``cmd.q_cmd``) it also writes
    ``ctrl = u_ff + u_PD`` (K_P, K_D given at init), clipped to the torque limits with
    ``clip_ctrl=True`` and also into ``ctrl_copy`` when given. Outputs are exposed as torch views
    via ``out()``.

    ``layout``: ``"fused"`` (default: one kernel, one thread per world), ``"split"`` (three
    kernels with 90 / 1 / 23 threads per world, see ``warp_kernels``) or ``"split_rhs"`` (four
    kernels: 90 / 7 / 1 / 23). ``block_dim``: CUDA threads per block of every launch (default 64:
    small blocks spread 8192 one-thread worlds over all SMs, where Warp's usual 256 leaves most
    idle; the measured layouts and block sizes are in docs/PERF.md, "Controller").
    """

    def __init__(
        self,
        nworld: int,
        params: CentroidalParams,
        device: str = "cpu",
        K_P=None,
        K_D=None,
        block_dim: int = 64,
        layout: str = "fused",
    ):
        if block_dim < 1:
            raise ValueError(f"CentroidalWarp: block_dim must be >= 1, got {block_dim}")
        if layout not in LAYOUTS:
            raise ValueError(f"CentroidalWarp: layout must be one of {LAYOUTS}, got {layout!r}")
        self.block_dim = int(block_dim)
        self.layout = layout
        self.N = int(nworld)
        self.params = params
        self.device = wp.get_device(device)
        d, N = self.device, self.N
        f32 = np.float32
        self._W = wp.array(params.torque_weight().astype(f32), dtype=wp.float32, device=d)
        self._tau = wp.array(np.asarray(params.tau_limit, dtype=f32), dtype=wp.float32, device=d)
        self._K_vel = wp.array(params.K_vel().astype(f32), dtype=wp.float32, device=d)
        self._K_contact = wp.array(params.contact_weight().astype(f32), dtype=wp.float32, device=d)
        self._ones = wp.ones(N, dtype=wp.float32, device=d)
        self._zeros_r = wp.zeros((N, 6), dtype=wp.float32, device=d)
        self._empty_u = wp.zeros((0, NU), dtype=wp.float32, device=d)
        kp = np.zeros(NU) if K_P is None else np.broadcast_to(np.asarray(K_P, dtype=np.float64), (NU,))
        kd = np.zeros(NU) if K_D is None else np.broadcast_to(np.asarray(K_D, dtype=np.float64), (NU,))
        self._has_gains = K_P is not None and K_D is not None
        self._K_P = wp.array(kp.astype(f32), dtype=wp.float32, device=d)
        self._K_D = wp.array(kd.astype(f32), dtype=wp.float32, device=d)
        self.F_star = wp.zeros((N, 12), dtype=wp.float32, device=d)
        self.u_ff = wp.zeros((N, NU), dtype=wp.float32, device=d)
        self.u_ff_raw = wp.zeros((N, NU), dtype=wp.float32, device=d)
        self.xddot_cmd = wp.zeros((N, 6), dtype=wp.float32, device=d)
        if layout in ("split", "split_rhs"):  # scratch of the assemble -> solve hand-over
            self._Q = wp.zeros((N, 12, 12), dtype=wp.float32, device=d)
            self._c = wp.zeros((N, 12), dtype=wp.float32, device=d)
        if layout == "split_rhs":
            self._Zz = wp.zeros((N, 7, 12), dtype=wp.float32, device=d)

    def launch(
        self,
        state: ControllerState,
        cmd: ControllerCommand,
        noise: ControllerNoise | None = None,
        *,
        qpos=None,
        qvel=None,
        ctrl=None,
        clip_ctrl: bool = False,
        ctrl_copy=None,
    ) -> None:
        """One controller evaluation for all worlds (see the class docstring); no host sync."""
        N = self.N
        noise_d = noise.as_dict() if noise is not None else {}
        check_shapes("CentroidalWarp.launch", {**state.as_dict(), **cmd.as_dict(), **noise_d}, N=N)
        q_cmd = cmd.q_cmd
        pd = (q_cmd, qpos, qvel, ctrl)
        with_pd = all(x is not None for x in pd)
        if any(x is not None for x in pd) and not with_pd:
            raise ValueError(
                "CentroidalWarp.launch: pass all of cmd.q_cmd, qpos, qvel, ctrl for the PD sum, or none"
            )
        if with_pd and not self._has_gains:
            raise ValueError("CentroidalWarp.launch: PD sum requested but K_P/K_D were not given at init")
        if ctrl_copy is not None and not with_pd:
            raise ValueError("CentroidalWarp.launch: ctrl_copy needs the PD sum (q_cmd, qpos, qvel, ctrl)")
        for name, x, shape in (
            ("q_cmd", q_cmd, (N, NU)),
            ("qpos", qpos, (N, NUM_QPOS)),
            ("qvel", qvel, (N, NUM_DOF)),
            ("ctrl", ctrl, (N, NU)),
            ("ctrl_copy", ctrl_copy, (N, NU)),
        ):
            if x is not None and tuple(x.shape) != shape:
                raise ValueError(
                    f"CentroidalWarp.launch: {name} has shape {tuple(x.shape)}, expected {shape}"
                )
        one, empty, p = self._ones, self._empty_u, self.params
        s = state
        J_ = _as_wp("J", s.J, (N, 12, NUM_DOF))
        H_ = _as_wp("H", s.H, (N, NUM_DOF))
        r_ = _as_wp("r", s.r, (N, 6))
        m_ = _as_wp("m", s.m, (N,))
        I_c_ = _as_wp("I_c", s.I_c, (N, 9))
        xdot_ = _as_wp("xdot", s.xdot, (N, 6))
        xdot_cmd_ = _as_wp("xdot_cmd", cmd.xdot_cmd, (N, 6))
        u_ref_ = _as_wp("u_ref", cmd.u_ref, (N, NU))
        w_ = _as_wp("w", cmd.w, (N, 2))
        if noise is None:
            ms, isc, jsc, r_off = one, one, one, self._zeros_r
        else:
            ms = _as_wp("mass_scale", noise.mass_scale, (N,))
            isc = _as_wp("inertia_scale", noise.inertia_scale, (N,))
            jsc = _as_wp("jac_scale", noise.jac_scale, (N,))
            r_off = _as_wp("r_offset", noise.r_offset, (N, 6))
        if with_pd:
            pd_in = [_as_wp("q_cmd", q_cmd, (N, NU)), _as_wp("qpos", qpos, (N, NUM_QPOS)),
                     _as_wp("qvel", qvel, (N, NUM_DOF))]  # fmt: skip
            ctrl_ = _as_wp("ctrl", ctrl, (N, NU))
            copy_ = empty if ctrl_copy is None else _as_wp("ctrl_copy", ctrl_copy, (N, NU))
        else:
            pd_in, ctrl_, copy_ = [empty, empty, empty], empty, empty
        flags = [int(with_pd), int(bool(clip_ctrl))]
        torque_out = [self.u_ff, self.u_ff_raw, ctrl_, copy_]
        kw = dict(device=self.device, block_dim=self.block_dim)
        g, w_lo, w_hi, eps = float(p.gravity), float(p.w_min), float(p.w_max), float(p.eps_reg)
        if self.layout == "fused":
            wp.launch(
                K.fused_kernel, dim=N,
                inputs=[J_, H_, r_, m_, I_c_, xdot_, xdot_cmd_, u_ref_, w_, ms, isc, jsc, r_off,
                        self._W, self._tau, self._K_vel, self._K_contact, g, w_lo, w_hi, eps, *flags, *pd_in,
                        self._K_P, self._K_D],
                outputs=[self.F_star, self.u_ff, self.u_ff_raw, self.xddot_cmd, ctrl_, copy_], **kw,
            )  # fmt: skip
            return
        wp.launch(
            K.assemble_kernel, dim=(N, K.NQ_THREADS),
            inputs=[J_, u_ref_, w_, jsc, self._W, self._K_contact, w_lo, w_hi],
            outputs=[self._Q, self._c], **kw,
        )  # fmt: skip
        srb = [r_, m_, I_c_, xdot_, xdot_cmd_, ms, isc, r_off, self._K_vel, g, eps]
        if self.layout == "split":
            wp.launch(K.solve_kernel, dim=N, inputs=[self._Q, self._c, *srb],
                      outputs=[self.F_star, self.xddot_cmd], **kw)  # fmt: skip
        else:
            wp.launch(K.column_solve_kernel, dim=(N, 7), inputs=[self._Q, self._c, r_, r_off, eps],
                      outputs=[self._Zz], **kw)  # fmt: skip
            wp.launch(K.multiplier_kernel, dim=N, inputs=[self._Zz, *srb],
                      outputs=[self.F_star, self.xddot_cmd], **kw)  # fmt: skip
        wp.launch(
            K.torque_kernel, dim=(N, NU),
            inputs=[J_, H_, self.F_star, jsc, self._tau, *flags, *pd_in, self._K_P, self._K_D],
            outputs=torque_out, **kw,
        )  # fmt: skip

    def out(self) -> ControllerOutput:
        """Torch views (zero-copy) of the persistent outputs, contract shapes."""
        return ControllerOutput(
            F_star=wp.to_torch(self.F_star).view(self.N, 2, 6),
            u_ff=wp.to_torch(self.u_ff),
            u_ff_raw=wp.to_torch(self.u_ff_raw),
            xddot_cmd=wp.to_torch(self.xddot_cmd),
        )
