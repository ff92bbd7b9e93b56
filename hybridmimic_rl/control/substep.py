"""The 500 Hz substep hook: ``u = clip(u_FF + u_PD, +-tau_limit)`` (paper eq. 5) with fresh
model terms (J, H, r, xdot) at every physics substep.

The command (``q_cmd``, ``u_ref``, ``w``, ``xdot_cmd``) and the HybridMimic-input noise live in
persistent tensors the env writes once per policy step *before* ``backend.step``; the hook only
reads the backend's views and writes persistent outputs (``out``: F*, u_FF, u_FF before clipping,
xddot_cmd; ``u``, ``u_pd``, ``xdot_prev``) in place, so it is graph-capturable when its maths is
(the fused Warp kernel on warp + cuda) and plain torch otherwise. The backend (``sim``) provides
``qpos, qvel, ctrl, foot_jac, qfrc_bias, foot_pos, com_pos, com_vel, base_ang_vel_w,
total_mass, inertia_com`` as batched torch views (:class:`hybridmimic_rl.sim.base.Backend`).
"""

from __future__ import annotations

import torch

from robots.t1 import constants as C

from .centroidal_torch import centroidal_torch
from .params import CentroidalParams
from .types import ControllerCommand, ControllerNoise, ControllerOutput, ControllerState


class SubstepController:
    """Persistent buffers + the hook ``__call__(sim)``; ``params`` None: PD only (BeyondMimic)."""

    def __init__(
        self,
        num_envs: int,
        device: torch.device,
        params: CentroidalParams | None,
        K_P: torch.Tensor,
        K_D: torch.Tensor,
        tau_limit: torch.Tensor,
        noise: ControllerNoise,
        use_warp_kernel: bool = False,
        warp_layout: str = "fused",
        warp_block_dim: int = 64,
    ) -> None:
        n, N = C.NUM_JOINTS, num_envs
        z = dict(device=device, dtype=torch.float32)
        self.hybrid, self.params = params is not None, params
        self.K_P, self.K_D, self.tau_limit, self.noise = K_P, K_D, tau_limit, noise
        self.cmd = ControllerCommand(  # written once per policy step
            u_ref=torch.zeros(N, n, **z), w=torch.zeros(N, 2, **z), xdot_cmd=torch.zeros(N, 6, **z),
            q_cmd=torch.zeros(N, n, **z),
        )  # fmt: skip
        self.out = ControllerOutput(  # of the last substep
            F_star=torch.zeros(N, 2, 6, **z), u_ff=torch.zeros(N, n, **z), u_ff_raw=torch.zeros(N, n, **z),
            xddot_cmd=torch.zeros(N, 6, **z),
        )  # fmt: skip
        self.u_pd = torch.zeros(N, n, **z)
        self.u = torch.zeros(N, n, **z)
        self.xdot_prev = torch.zeros(N, 6, **z)  # xdot at the start of the last substep
        self.r = torch.zeros(N, 2, 3, **z)
        self.tau_limit_neg = -tau_limit
        self.warp = None
        if self.hybrid and use_warp_kernel:
            from .centroidal_warp import CentroidalWarp  # lazy: loads Warp

            self.warp = CentroidalWarp(
                N, params, device=str(device), K_P=K_P.cpu().numpy(), K_D=K_D.cpu().numpy(),
                block_dim=warp_block_dim, layout=warp_layout,
            )  # fmt: skip
            self.out = self.warp.out()  # zero-copy views of the kernel's persistent outputs

    def reset_outputs(self, mask: torch.Tensor) -> None:
        """Zero the outputs of the envs where ``mask (N,)`` is True (in place, no host sync)."""
        for t in (*self.out.as_dict().values(), self.u_pd, self.u):
            t.masked_fill_(mask.view(-1, *([1] * (t.dim() - 1))), 0.0)

    def state(self, sim) -> ControllerState:
        """This substep's model terms: the backend's views, ``r`` and ``xdot`` assembled in place."""
        self.xdot_prev[:, :3].copy_(sim.com_vel)
        self.xdot_prev[:, 3:].copy_(sim.base_ang_vel_w)
        torch.sub(sim.foot_pos, sim.com_pos.unsqueeze(1), out=self.r)
        return ControllerState(J=sim.foot_jac, H=sim.qfrc_bias, r=self.r, m=sim.total_mass,
                               I_c=sim.inertia_com, xdot=self.xdot_prev)  # fmt: skip

    def __call__(self, sim) -> None:
        if self.warp is not None:
            # F*, u_FF and u = clip(u_FF + u_PD) in Warp kernels, written to ``u`` and ``sim.ctrl``;
            # only in-place torch ops around them: the whole substep loop is CUDA-graph capturable
            self.warp.launch(self.state(sim), self.cmd, self.noise, qpos=sim.qpos, qvel=sim.qvel, ctrl=self.u,
                             clip_ctrl=True, ctrl_copy=sim.ctrl)  # fmt: skip
            return
        # u_PD = K_P (q_cmd - q) - K_D qd (eq. 6), in place: the BeyondMimic hook never allocates
        torch.sub(self.cmd.q_cmd, sim.qpos[:, 7:], out=self.u_pd)
        self.u_pd.mul_(self.K_P).addcmul_(self.K_D, sim.qvel[:, 6:], value=-1.0)
        if self.hybrid:
            res = centroidal_torch(self.state(sim), self.cmd, self.params, self.noise)
            for name, t in self.out.as_dict().items():
                t.copy_(getattr(res, name))
            torch.add(self.out.u_ff, self.u_pd, out=self.u)
        else:
            self.u.copy_(self.u_pd)
        torch.clamp(self.u, self.tau_limit_neg, self.tau_limit, out=self.u)  # u = clip(u_FF + u_PD)
        sim.ctrl.copy_(self.u)
