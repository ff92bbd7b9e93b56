"""mujoco_warp backend: nworld worlds on Warp's ``cpu`` or ``cuda`` device, zero-copy torch views.

Substep (see ``base``)::

    hook(backend) -> mjw.step2 -> (contact kernel, last substep) -> mjw.step1 -> controller kernels

On cuda, ``step(n)`` (n substeps + hook) is captured once as a CUDA graph with
``wp.ScopedCapture`` and replayed (re-captured when the hook or n changes); on cpu it runs
eagerly; inside a caller's ``torch.cuda.graph`` capture (``external_capture``, the env's whole-step
graph) the same kernels are recorded inline into that capture.  Warp runs on its own stream;
each public call orders it against torch's current stream with stream waits (no host sync).
Domain randomisation writes the batched model arrays in place, so a captured graph stays valid.

Streams: Warp keeps one registry entry per raw CUDA stream handle; ``wp.Stream(cuda_stream=h)``
(what ``wp.stream_from_torch`` makes) registers ``h`` and that object's ``__del__`` *unregisters*
it, for every other wrapper of ``h`` too. A temporary wrapper of a stream that another wrapper
later captures on therefore breaks ``wp.capture_begin`` ("Warp error: unknown stream", seen on an
H200 on 2026-12-24). So every torch stream gets exactly one Warp wrapper for the whole process,
:func:`warp_stream_of` (kept alive in ``_WARP_STREAMS``); nothing else in the project may call
``wp.stream_from_torch`` (``tests/test_sim_warp_streams.py``).

Overflow of the contact/constraint buffers is detected on the host in ``check()``
(mujoco_warp's ``overflow`` bitmask, ``nacon``, ``nefc``). The solver reaching its iteration or
line-search cap is not an overflow: mujoco_warp's printed warning for it is switched off
(``opt.warn_overflow``) and ``solver_caps`` counts it per world instead (``K.solver_cap_kernel``
after every ``step2``; the env logs the sum per policy step).
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from pathlib import Path

import mujoco
import mujoco_warp as mjw
import numpy as np
import torch
import warp as wp

from hybridmimic_rl.sim import warp_kernels as K
from hybridmimic_rl.sim.base import (
    SimOverflowError,
    SubstepHook,
    apply_solver_caps,
    as_array,
    as_env_ids,
    build_index,
    check_masked_state,
    check_nworld,
    load_mj_model,
    options_from_dict,
)
from hybridmimic_rl.sim.mjc import subtree_mass
from robots.t1.constants import T1_XML

_BATCHED = ("body_mass", "body_subtreemass", "body_ipos", "geom_friction")
_SOLVER_CAP = int(mjw.OverflowType.ITERATIONS | mjw.OverflowType.LS_ITERATIONS)
SOLVER_CAP_KINDS = ("iterations", "linesearch")  # columns of ``WarpBackend.solver_caps``


@dataclass
class WarpCfg:
    """mujoco_warp buffer sizes (per world; measured on T1 falls: <= 13 contacts, <= 77 rows)."""

    nconmax: int = 24  # contacts per world (pooled over worlds: naconmax = nconmax * nworld)
    njmax: int = 128  # constraint rows per world (23 joint-friction rows + 4 per contact + limits)
    graph: bool = True  # capture step(n) as a CUDA graph on cuda devices
    # mujoco_warp's ``opt.graph_conditional``: the solver loop as a conditional graph node
    # (``wp.capture_while``: exits when every world converged); False runs opt.iterations always
    graph_conditional: bool = True
    iterations: int | None = None  # constraint-solver iteration cap (None: the MJCF's opt.iterations)
    ls_iterations: int | None = None  # line-search cap (None: the MJCF's opt.ls_iterations)


_WARP_STREAMS: dict[tuple[int, int], wp.Stream] = {}  # (device index, torch stream handle) -> wrapper


def warp_stream_of(torch_stream: torch.cuda.Stream) -> wp.Stream:
    """The process's one Warp wrapper of ``torch_stream`` (made on first use, never released).

    Warp's stream registry is keyed by the raw handle and a wrapper's ``__del__`` removes the key
    for all wrappers of that handle (see the module docstring), so wrappers must never be
    temporary: every call for the same torch stream returns the same object."""
    key = (int(torch_stream.device.index or 0), int(torch_stream.cuda_stream))
    ws = _WARP_STREAMS.get(key)
    if ws is None:
        ws = _WARP_STREAMS[key] = wp.stream_from_torch(torch_stream)
    return ws


def _wp_device(device: str):
    if not isinstance(device, str) or not (device == "cpu" or device.startswith("cuda")):
        raise ValueError(f"sim(warp): unsupported device {device!r} (use 'cpu' or 'cuda[:i]')")
    try:
        return wp.get_device(device)
    except (RuntimeError, ValueError) as err:
        raise ValueError(f"sim(warp): device {device!r} is not available: {err}") from err


class WarpBackend:
    """Batched interface over mujoco_warp (see docs/INTERFACES.md)."""

    name = "warp"

    def __init__(self, nworld: int, device: str = "cpu", model_path: str | Path = T1_XML, **cfg):
        self.cfg: WarpCfg = options_from_dict(WarpCfg, cfg)
        self.nworld = check_nworld(nworld)
        if self.cfg.nconmax <= 0 or self.cfg.njmax <= 0:
            raise ValueError(f"sim(warp): nconmax/njmax must be positive, got {self.cfg}")
        wp.init()
        self.wp_device = _wp_device(device)
        self.device = torch.device("cpu" if self.wp_device.is_cpu else f"cuda:{self.wp_device.ordinal}")
        self.model_path = Path(model_path)
        self.mj_model = load_mj_model(self.model_path)
        apply_solver_caps(self.mj_model, self.cfg.iterations, self.cfg.ls_iterations)
        self.idx = build_index(self.mj_model)
        mjd = mujoco.MjData(self.mj_model)
        if self.mj_model.nkey:  # home keyframe; no mj_forward: contacts are made by our step1 below
            mujoco.mj_resetDataKeyframe(self.mj_model, mjd, 0)
        N = self.nworld
        with wp.ScopedDevice(self.wp_device):
            self.m = mjw.put_model(self.mj_model, batch_sizes={k: N for k in _BATCHED})
            # counted in ``solver_caps`` rather than printed (one line per event, ~20 per iteration)
            self.m.opt.warn_overflow = int(self.m.opt.warn_overflow) & ~_SOLVER_CAP
            self.m.opt.graph_conditional = bool(self.cfg.graph_conditional)
            self.d = mjw.put_data(
                self.mj_model, mjd, nworld=N, nconmax=self.cfg.nconmax, njmax=self.cfg.njmax
            )
            self._alloc()
        self._hook: SubstepHook | None = None
        self._graphs: dict[int, object] = {}
        self._stale = False
        self._external = False  # inside a caller's torch CUDA-graph capture (``external_capture``)
        with self._ordered():
            self._step1()

    # ------------------------------------------------------------------ buffers and views
    def _alloc(self) -> None:
        N, ix, m, d = self.nworld, self.idx, self.m, self.d
        nb, nv = ix.nb, ix.nv
        t = wp.to_torch
        self.qpos, self.qvel, self.ctrl, self.time = t(d.qpos), t(d.qvel), t(d.ctrl), t(d.time)
        self.body_pos_w = t(d.xpos)[:, 1:]
        self.body_quat_w = t(d.xquat)[:, 1:]
        self.qfrc_bias = t(d.qfrc_bias)
        self.com_pos = t(d.subtree_com)[:, ix.root_body]
        self.base_ang_vel_w = t(d.cvel)[:, ix.root_body, 0:3]
        shapes = {
            "foot_jac": (N, 2, 6, nv), "foot_pos": (N, 2, 3), "com_vel": (N, 3), "inertia_com": (N, 3, 3),
            "body_lin_vel_w": (N, nb, 3), "body_ang_vel_w": (N, nb, 3), "foot_wrench": (N, 2, 6),
            "body_contact_force": (N, nb),
        }
        self._wp = {k: wp.zeros(s, dtype=float) for k, s in shapes.items()}
        for k, a in self._wp.items():
            setattr(self, k, t(a))
        self.solver_cap_kinds = SOLVER_CAP_KINDS
        self._solver_caps = wp.zeros((N, len(SOLVER_CAP_KINDS)), dtype=int)
        self.solver_caps = t(self._solver_caps)  # (N, 2) int32 substep counts since the last zero_()
        self.foot_normal_force = self.foot_wrench[:, :, 2]
        self._foot_site = wp.array(np.array(ix.foot_sites, dtype=np.int32), dtype=int)
        self._foot_body = wp.array(np.array(ix.foot_bodies, dtype=np.int32), dtype=int)
        self._body_mass, self._body_ipos = t(m.body_mass), t(m.body_ipos)
        self._subtreemass, self._geom_friction = t(m.body_subtreemass), t(m.geom_friction)
        self.default_body_mass = self._body_mass[0, 1:].clone()
        self.default_body_com = self._body_ipos[0, 1:].clone()
        self.total_mass = self._body_mass[:, 1:].sum(-1)
        # persistent inputs of the (captured) masked reset
        self._reset_wp = {
            "mask": wp.zeros(N, dtype=bool), "qpos": wp.zeros((N, ix.nq), dtype=float),
            "qvel": wp.zeros((N, nv), dtype=float),
        }
        self._reset_in = {k: t(a) for k, a in self._reset_wp.items()}
        self._reset_graph = None

    @contextlib.contextmanager
    def _ordered(self):
        """Run Warp work on the Warp device, ordered after / before torch's current stream; torch
        ops inside the block run on Warp's stream too, in order with the Warp launches (whatever
        stream the caller's torch work uses)."""
        with wp.ScopedDevice(self.wp_device):
            if self.wp_device.is_cpu:
                yield
                return
            ts = warp_stream_of(torch.cuda.current_stream(self.device))
            ws = self.wp_device.stream
            ws.wait_stream(ts)
            with torch.cuda.stream(wp.stream_to_torch(ws)):
                yield
            ts.wait_stream(ws)

    def warp_stream(self, torch_stream: torch.cuda.Stream) -> wp.Stream:
        """The Warp wrapper of a torch stream (:func:`warp_stream_of`: one per stream per process;
        call it before a capture so that ``external_capture`` creates nothing while capturing)."""
        return warp_stream_of(torch_stream)

    @contextlib.contextmanager
    def external_capture(self):
        """Join a CUDA-graph capture the caller runs with ``torch.cuda.graph`` (the env's whole-step
        graph): Warp launches go to torch's capturing stream, Warp is told that the capture is
        external (``wp.capture_begin(external=True)``: its allocations and ``capture_while`` /
        ``capture_if`` become graph nodes), and ``step`` / ``reset_masked`` record their kernels
        inline instead of launching their own graphs (a graph launch cannot be captured)."""
        if self.wp_device.is_cpu:
            raise RuntimeError("sim(warp): external_capture needs a cuda device")
        if not torch.cuda.is_current_stream_capturing():
            raise RuntimeError("sim(warp): external_capture must run inside a torch.cuda.graph capture")
        ws = self.warp_stream(torch.cuda.current_stream(self.device))
        with wp.ScopedDevice(self.wp_device), wp.ScopedStream(ws, sync_enter=False):
            wp.capture_begin(
                device=self.wp_device, stream=ws, external=True, capture_mode=wp.CaptureMode.THREAD_LOCAL
            )
            self._external = True
            try:
                yield
            finally:
                self._external = False
                wp.capture_end(device=self.wp_device, stream=ws)

    # ------------------------------------------------------------------ kernels
    def _controller_inputs(self) -> None:
        m, d, N = self.m, self.d, self.nworld
        o = self._wp
        wp.launch(
            K.foot_jac_kernel, dim=(N, 2, m.nv),
            inputs=[m.body_parentid, m.body_rootid, m.dof_bodyid, m.body_isdofancestor, d.subtree_com, d.cdof,
                    d.site_xpos, self._foot_site, self._foot_body],
            outputs=[o["foot_jac"], o["foot_pos"]],
        )
        wp.launch(
            K.centroidal_kernel, dim=N,
            inputs=[m.nbody, self.idx.root_body, m.body_rootid, m.body_mass, m.body_inertia, d.xpos, d.xipos,
                    d.ximat, d.subtree_com, d.cvel],
            outputs=[o["com_vel"], o["inertia_com"], o["body_lin_vel_w"], o["body_ang_vel_w"]],
        )

    def _contact_outputs(self) -> None:
        m, d, o = self.m, self.d, self._wp
        wp.launch(K.zero_contact_kernel, dim=(self.nworld, max(12, self.idx.nb)),
                  inputs=[], outputs=[o["foot_wrench"], o["body_contact_force"]])
        c = d.contact
        wp.launch(
            K.contact_wrench_kernel, dim=d.naconmax,
            inputs=[int(m.opt.cone), self.idx.floor_geom, m.geom_bodyid, self._foot_body, self._foot_site,
                    d.site_xpos, d.naconmax, d.njmax, d.nacon, c.pos, c.frame, c.friction, c.dim, c.geom,
                    c.efc_address, c.worldid, c.adhesion, d.efc.force],
            outputs=[o["foot_wrench"], o["body_contact_force"]],
        )

    def _count_solver_caps(self) -> None:
        OT = mjw.OverflowType
        wp.launch(K.solver_cap_kernel, dim=self.nworld,
                  inputs=[_SOLVER_CAP, int(OT.ITERATIONS), int(OT.LS_ITERATIONS)],
                  outputs=[self.d.overflow, self._solver_caps])  # fmt: skip

    def _step1(self) -> None:
        mjw.step1(self.m, self.d)
        self._controller_inputs()
        self._stale = False

    def _substeps(self, nsubsteps: int) -> None:
        for k in range(nsubsteps):
            if self._hook is not None:
                self._hook(self)
            mjw.step2(self.m, self.d)
            self._count_solver_caps()
            if k == nsubsteps - 1:
                self._contact_outputs()
            self._step1()

    def _capture(self, nsubsteps: int):
        """Capture step(nsubsteps) (hook included) as one CUDA graph; the hook must not allocate."""
        ws = self.wp_device.stream
        self._substeps(nsubsteps)  # warm-up: loads modules, lets the hook touch its buffers
        alloc0 = torch.cuda.memory_stats(self.device).get("allocation.all.allocated", 0)
        with torch.cuda.stream(wp.stream_to_torch(ws)):
            with wp.ScopedCapture(device=self.wp_device, stream=ws) as cap:
                self._substeps(nsubsteps)
        if torch.cuda.memory_stats(self.device).get("allocation.all.allocated", 0) != alloc0:
            raise RuntimeError(
                "sim(warp): the substep hook allocated torch memory during CUDA-graph capture; "
                "use in-place / out= ops on persistent buffers"
            )
        return cap.graph

    # ------------------------------------------------------------------ public API
    def step(self, nsubsteps: int = 1) -> None:
        if not isinstance(nsubsteps, int) or nsubsteps < 1:
            raise ValueError(f"sim: nsubsteps must be a positive int, got {nsubsteps!r}")
        if self._external:  # recorded into the caller's capture, on its stream
            if self._stale:
                self._step1()
            self._substeps(nsubsteps)
            return
        with self._ordered():
            if self._stale:
                self._step1()
            if self.wp_device.is_cpu or not self.cfg.graph:
                self._substeps(nsubsteps)
                return
            graph = self._graphs.get(nsubsteps)
            if graph is None:
                graph = self._graphs[nsubsteps] = self._capture(nsubsteps)
            wp.capture_launch(graph, stream=self.wp_device.stream)

    def set_substep_hook(self, fn: SubstepHook | None) -> None:
        if fn is not None and not callable(fn):
            raise TypeError(f"sim: substep hook must be callable, got {type(fn).__name__}")
        if fn is not self._hook:
            self._graphs.clear()
        self._hook = fn

    def set_ctrl(self, u) -> None:
        if tuple(u.shape) != tuple(self.ctrl.shape):
            raise ValueError(f"sim: ctrl must have shape {tuple(self.ctrl.shape)}, got {tuple(u.shape)}")
        self.ctrl.copy_(u)

    def reset(self, env_ids, qpos, qvel) -> None:
        """Reset ``env_ids`` to rows of ``qpos (len, nq)`` / ``qvel (len, nv)`` (host-validated);
        step1 for all worlds (the masked path below)."""
        ids = as_env_ids(env_ids, self.nworld)
        q = torch.as_tensor(as_array(qpos, (len(ids), self.idx.nq), "qpos"), dtype=torch.float32)
        v = torch.as_tensor(as_array(qvel, (len(ids), self.idx.nv), "qvel"), dtype=torch.float32)
        if not len(ids):
            return
        tid = torch.as_tensor(ids, device=self.device)
        mask = torch.zeros(self.nworld, dtype=torch.bool, device=self.device)
        mask[tid] = True
        qf = torch.zeros_like(self.qpos)  # rows outside the mask are ignored
        vf = torch.zeros_like(self.qvel)
        qf[tid], vf[tid] = q.to(self.device), v.to(self.device)
        self.reset_masked(mask, qf, vf)

    def reset_masked(self, mask: torch.Tensor, qpos: torch.Tensor, qvel: torch.Tensor) -> None:
        """Device-side reset (no host sync): worlds where ``mask (N,)`` is True get their rows of
        ``qpos (N, nq)`` / ``qvel (N, nv)`` (float32, on the backend's device; other rows are
        ignored) and zero time, warm start, controls, applied forces and contact outputs
        (``K.masked_reset_kernel``); then one step1 for all worlds. On cuda the kernel + step1 are
        one captured CUDA graph reading persistent input buffers (mujoco_warp's own
        ``reset_data`` builds its kernels on every call: host time per reset, docs/PERF.md). Values
        are not validated on the host: a non-finite state shows up in ``check()`` and in the
        env's physics-failure termination of the next step."""
        check_masked_state(self, mask, qpos, qvel)
        ordered = contextlib.nullcontext() if self._external else self._ordered()
        with ordered:
            self._reset_in["mask"].copy_(mask)
            self._reset_in["qpos"].copy_(qpos)
            self._reset_in["qvel"].copy_(qvel)
            if self._external or self.wp_device.is_cpu or not self.cfg.graph:
                self._reset_and_step1()  # eager, or recorded into the caller's capture
                return
            if self._reset_graph is None:
                self._reset_and_step1()  # warm-up: loads the modules; this call's reset
                with torch.cuda.stream(wp.stream_to_torch(self.wp_device.stream)):
                    with wp.ScopedCapture(device=self.wp_device, stream=self.wp_device.stream) as cap:
                        self._reset_and_step1()
                self._reset_graph = cap.graph
            else:
                wp.capture_launch(self._reset_graph, stream=self.wp_device.stream)

    def _reset_and_step1(self) -> None:
        d, r, o = self.d, self._reset_wp, self._wp
        wp.launch(
            K.masked_reset_kernel, dim=self.nworld,
            inputs=[r["mask"], r["qpos"], r["qvel"]],
            outputs=[d.qpos, d.qvel, d.time, d.qacc_warmstart, d.ctrl, d.act, d.qfrc_applied, d.xfrc_applied,
                     o["foot_wrench"], o["body_contact_force"]],
        )  # fmt: skip
        self._step1()

    def check(self) -> torch.Tensor:
        """Host-side health check: raise SimOverflowError on buffer overflow; return NaN worlds."""
        with self._ordered():
            overflow = self.d.overflow.numpy()
            nacon = int(self.d.nacon.numpy()[0])
            nefc = self.d.nefc.numpy()
        # ITERATIONS / LS_ITERATIONS only say the solver hit its iteration cap (a converged-enough
        # solution, as MuJoCo C accepts too; counted in ``solver_caps`` and cleared after every
        # step2); every other flag is a real buffer overflow.
        overflow = overflow & ~_SOLVER_CAP
        bad_w = np.flatnonzero(overflow)
        if len(bad_w) or nacon > self.d.naconmax or np.any(nefc > self.d.njmax):
            flags = sorted({mjw.OverflowType(int(f)).name or str(int(f)) for f in overflow[bad_w]})
            raise SimOverflowError(
                f"sim(warp): buffer overflow in worlds {bad_w[:10].tolist()} flags={flags}; nacon={nacon} "
                f"(naconmax={self.d.naconmax}, nconmax={self.cfg.nconmax}/world), max nefc={int(nefc.max())} "
                f"(njmax={self.d.njmax}); raise nconmax/njmax"
            )
        finite = torch.isfinite(self.qpos).all(-1) & torch.isfinite(self.qvel).all(-1)
        return torch.nonzero(~finite).flatten()

    # ------------------------------------------------------------------ domain randomisation
    def set_body_mass(self, env_ids, mass) -> None:
        ids = as_env_ids(env_ids, self.nworld)
        a = as_array(mass, (len(ids), self.idx.nb), "mass")
        if np.any(a <= 0):
            raise ValueError("sim: body masses must be positive")
        full = np.concatenate([np.zeros((len(ids), 1)), a], axis=1)
        sub = np.stack([subtree_mass(self.mj_model, row) for row in full]) if len(ids) else full
        tid = torch.as_tensor(ids, device=self.device)
        self._body_mass[tid, 1:] = torch.as_tensor(a, dtype=torch.float32, device=self.device)
        self._subtreemass[tid] = torch.as_tensor(sub, dtype=torch.float32, device=self.device)
        self.total_mass[tid] = self._body_mass[tid, 1:].sum(-1)
        self._stale = True

    def set_body_com(self, env_ids, ipos) -> None:
        ids = as_env_ids(env_ids, self.nworld)
        a = as_array(ipos, (len(ids), self.idx.nb, 3), "ipos")
        tid = torch.as_tensor(ids, device=self.device)
        self._body_ipos[tid, 1:] = torch.as_tensor(a, dtype=torch.float32, device=self.device)
        self._stale = True

    def set_foot_friction(self, env_ids, mu) -> None:
        """Foot-floor sliding friction per world (written to foot geoms and floor; see MjcBackend)."""
        ids = as_env_ids(env_ids, self.nworld)
        a = as_array(mu, (len(ids),), "mu")
        if np.any(a <= 0):
            raise ValueError("sim: friction must be positive")
        geoms = np.concatenate([*self.idx.foot_geoms, [self.idx.floor_geom]])
        geoms = torch.as_tensor(geoms, device=self.device)
        tid = torch.as_tensor(ids, device=self.device)
        vals = torch.as_tensor(a, dtype=torch.float32, device=self.device)[:, None].expand(-1, len(geoms))
        sub = self._geom_friction[tid]
        sub[:, geoms, 0] = vals
        self._geom_friction[tid] = sub
        self._stale = True
