"""The 500 Hz substep hook: ``u = clip(u_FF + u_PD, +-tau_limit)`` (paper eq. 5) with fresh
J, H, r, xdot at every substep.

Action-derived inputs (``q_cmd``, ``u_ref``, ``w``, ``xdot_cmd``, the HybridMimic-input DR
multipliers) live in persistent tensors written once per policy step *before* ``backend.step``;
the hook only reads the backend's views and writes persistent outputs (``F_star``, ``u_ff``,
``u_ff_raw``, ``xddot_cmd``, ``u``, ``xdot_prev``) in place, so the same hook is graph-capturable
when its maths is graph-capturable (the fused Warp kernel on warp+cuda) and plain torch otherwise.
"""

from __future__ import annotations

import torch

from hybridmimic_rl.control import CentroidalParams, centroidal_torch
from robots.t1 import constants as C

from .events import ControllerNoise


class SubstepController:
    """Persistent buffers + the hook ``__call__(backend)`` used by :class:`MimicEnv`."""

    def __init__(
        self,
        num_envs: int,
        device: torch.device,
        hybrid: bool,
        params: CentroidalParams | None,
        K_P: torch.Tensor,
        K_D: torch.Tensor,
        tau_limit: torch.Tensor,
        noise: ControllerNoise,
        use_warp_kernel: bool = False,
        warp_layout: str = "fused",
        warp_block_dim: int = 256,
    ) -> None:
        n, N = C.NUM_JOINTS, num_envs
        z = dict(device=device, dtype=torch.float32)
        self.hybrid, self.params = hybrid, params
        self.K_P, self.K_D, self.tau_limit, self.noise = K_P, K_D, tau_limit, noise
        # inputs (written once per policy step)
        self.q_cmd = torch.zeros(N, n, **z)
        self.u_ref = torch.zeros(N, n, **z)
        self.w = torch.zeros(N, 2, **z)
        self.xdot_cmd = torch.zeros(N, 6, **z)
        # outputs of the last substep
        self.F_star = torch.zeros(N, 2, 6, **z)
        self.u_ff = torch.zeros(N, n, **z)
        self.u_ff_raw = torch.zeros(N, n, **z)
        self.xddot_cmd = torch.zeros(N, 6, **z)
        self.u_pd = torch.zeros(N, n, **z)
        self.u = torch.zeros(N, n, **z)
        self.xdot_prev = torch.zeros(N, 6, **z)  # xdot at the start of the last substep
        self.r = torch.zeros(N, 2, 3, **z)
        self.tau_limit_neg = -tau_limit
        self.warp = None
        if hybrid and use_warp_kernel:
            from hybridmimic_rl.control import CentroidalWarp  # lazy: loads Warp

            self.warp = CentroidalWarp(
                N, params, device=str(device), K_P=K_P.cpu().numpy(), K_D=K_D.cpu().numpy(),
                block_dim=warp_block_dim, layout=warp_layout,
            )  # fmt: skip
            out = self.warp.out()  # zero-copy views of the kernel's persistent outputs
            self.F_star, self.u_ff, self.u_ff_raw, self.xddot_cmd = (
                out.F_star,
                out.u_ff,
                out.u_ff_raw,
                out.xddot_cmd,
            )

    def reset_outputs(self, mask: torch.Tensor) -> None:
        """Zero the outputs of the envs where ``mask (N,)`` is True (in place, no host sync)."""
        for t in (self.F_star, self.u_ff, self.u_ff_raw, self.xddot_cmd, self.u_pd, self.u):
            t.masked_fill_(mask.view(-1, *([1] * (t.dim() - 1))), 0.0)

    def __call__(self, sim) -> None:
        if self.warp is not None:
            self._call_warp(sim)
            return
        # u_PD = K_P (q_cmd - q) - K_D qd (eq. 6), in place: the BeyondMimic hook never allocates
        torch.sub(self.q_cmd, sim.qpos[:, 7:], out=self.u_pd)
        self.u_pd.mul_(self.K_P).addcmul_(self.K_D, sim.qvel[:, 6:], value=-1.0)
        if self.hybrid:
            self.xdot_prev[:, :3].copy_(sim.com_vel)
            self.xdot_prev[:, 3:].copy_(sim.base_ang_vel_w)
            r = sim.foot_pos - sim.com_pos[:, None, :]
            out = centroidal_torch(
                sim.foot_jac, sim.qfrc_bias, r, sim.total_mass, sim.inertia_com, self.xdot_prev,
                self.xdot_cmd, self.u_ref, self.w, self.params,
                mass_scale=self.noise.mass, inertia_scale=self.noise.inertia,
                jac_scale=self.noise.jacobian, r_offset=self.noise.r_offset,
            )  # fmt: skip
            self.F_star.copy_(out.F_star)
            self.u_ff.copy_(out.u_ff)
            self.u_ff_raw.copy_(out.u_ff_raw)
            self.xddot_cmd.copy_(out.xddot_cmd)
            torch.add(self.u_ff, self.u_pd, out=self.u)
        else:
            self.u.copy_(self.u_pd)
        torch.clamp(self.u, self.tau_limit_neg, self.tau_limit, out=self.u)  # u = clip(u_FF + u_PD)
        sim.ctrl.copy_(self.u)

    def _call_warp(self, sim) -> None:
        """Warp kernels: F*, u_FF and u = clip(u_FF + u_PD) written to ``u`` and ``sim.ctrl``; only
        in-place torch ops (no allocation, no host sync), so the whole substep loop is CUDA-graph
        capturable."""
        self.xdot_prev[:, :3].copy_(sim.com_vel)
        self.xdot_prev[:, 3:].copy_(sim.base_ang_vel_w)
        torch.sub(sim.foot_pos, sim.com_pos.unsqueeze(1), out=self.r)
        self.warp.launch(
            sim.foot_jac, sim.qfrc_bias, self.r, sim.total_mass, sim.inertia_com, self.xdot_prev,
            self.xdot_cmd, self.u_ref, self.w,
            mass_scale=self.noise.mass, inertia_scale=self.noise.inertia, jac_scale=self.noise.jacobian,
            r_offset=self.noise.r_offset, q_cmd=self.q_cmd, qpos=sim.qpos, qvel=sim.qvel, ctrl=self.u,
            clip_ctrl=True, ctrl_copy=sim.ctrl,
        )  # fmt: skip
