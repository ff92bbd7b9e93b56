"""MimicEnv: the vectorised motion-mimicking environment (rsl-rl 5.x ``VecEnv``).

One policy step (50 Hz): check + clip the action -> scaled commands into the controller's
persistent buffers -> ``backend.step(decimation)`` (10 substeps of 2 ms, the controller runs in
the substep hook) -> phase += dt -> reference at the new phase -> terminations, rewards -> reset
of done envs -> pushes -> observations. Variants (``cfg.variant``) are described in
``actions.py``; reward terms in ``rewards.py``; observations in ``observations.py``; the
controller buffers read as env attributes (``F_star``, ``u_ff``, ``w`` ...) in ``controller_views.py``.

``xddot_sim`` (centroidal acceleration reward) is the finite difference of
``xdot = [com_vel; base_ang_vel_w]`` over the *last substep*, the same substep whose ``F*``,
``u_FF`` and ``xddot_cmd`` the HybridMimic rewards use (and whose contact solve gives ``F_sim``).
Rewards are multiplied by the policy dt when ``cfg.rewards.scale_by_dt`` (Isaac Lab's convention).

The device work of a step is ``_step_core``: no host reads, no Python state, resets and pushes
fixed-shape and masked (``_reset_masked`` -> ``sim.reset_masked``). On warp + cuda it is captured
once as a CUDA graph and replayed (``step_graph.StepGraph``, ``cfg.cuda_graph``). ``step`` itself
reads the device in two places: the action NaN check (before physics; the contract: no NaN
reaches the simulator) and one small copy of the episode statistics for the logs
(``_episode_stats``); ``backend.check()`` runs every ``terminations.check_interval`` steps.
The solver's iteration / line-search caps (mujoco_warp prints nothing for them, see
``sim.warp_backend``) are logged per step as ``Metrics/solver_caps_<kind>``: the number of
world-substeps of the step that stopped at the cap (``sim.solver_caps``, zeroed every step).
"""

from __future__ import annotations

import math

import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from hybridmimic_rl.control import CentroidalParams, ControllerNoise, SubstepController
from hybridmimic_rl.math.precision import fp32_matmul_precision
from hybridmimic_rl.sim import make_backend
from robots.t1 import constants as C

from . import events as E
from . import observations as O
from . import rewards as R
from . import terminations as T
from .actions import ActionScales, action_dim, check_actions, process_actions
from .clip_stats import clip_stats_for
from .commands import RefState, motion_command, relative_reference_bodies
from .config import SOLVER_CAPS_KEY, MimicEnvCfg
from .controller_views import ControllerViews
from .layout import env_layout
from .step_graph import StepGraph
from .terms import obs_dim


class MimicEnv(VecEnv, ControllerViews):
    """See the module docstring. ``clip`` overrides ``cfg.command.motion``: a MotionClip, or a loaded
    motion set (``motion.motion_set.ClipSet``); each env tracks one clip of the set (``clip_idx``)."""

    def __init__(self, cfg: MimicEnvCfg, clip=None) -> None:
        cfg.validate()
        self.cfg = cfg
        self.variant = cfg.variant  # the name (configs and checkpoints store it)
        self.variant_spec = cfg.variant_spec
        self.num_envs = cfg.num_envs
        self.num_actions = action_dim(cfg.variant)
        self.dt = cfg.policy_dt
        self.max_episode_length = int(math.ceil(cfg.terminations.max_episode_s / self.dt))
        from hybridmimic_rl.motion.motion_set import as_clip_set, load_motion_set

        clips = load_motion_set(cfg.command.motion) if clip is None else as_clip_set(clip, cfg.command.motion)
        self.sim = make_backend(cfg.backend, cfg.num_envs, device=cfg.device, **cfg.backend_cfg)
        self.device = self.sim.device
        dev, N = self.device, self.num_envs
        self.gen = torch.Generator(device=dev)
        self.gen.manual_seed(cfg.seed)
        self.motion, self.sampler = motion_command(clips, cfg, dev, self.gen)  # FCS: each clip's schedule
        self.clip_names = self.motion.names

        ids = lambda names: torch.tensor([C.BODY_NAMES.index(b) for b in names], device=dev)  # noqa: E731
        self.tracked_ids = ids(cfg.rewards.tracked_bodies)
        self.undesired_ids = ids(cfg.rewards.undesired_contact_bodies)
        self.ee_ids = ids(cfg.terminations.ee_bodies)
        f32 = dict(dtype=torch.float32, device=dev)
        self.tau_limit = torch.tensor(C.TORQUE_LIMIT, **f32)
        self.default_joint_pos = torch.tensor(C.DEFAULT_JOINT_POS, **f32)
        self.joint_range = torch.tensor(self.sim.mj_model.jnt_range[1:], **f32)
        self.scales = ActionScales.from_cfg(cfg, dev)
        bm = not self.variant_spec.hybrid
        K_P = torch.tensor(C.KP_BEYONDMIMIC if bm else C.KP_HYBRID, **f32)
        K_D = torch.tensor(C.KD_BEYONDMIMIC if bm else C.KD_HYBRID, **f32)
        cc = cfg.controller
        rtc = self.variant_spec.reference_torque_cost
        self.params = None if bm else CentroidalParams.from_cfg(cc, use_rtc=rtc)
        self.ctrl_noise = ControllerNoise.identity(N, dev)
        use_warp = cc.kernel == "warp" or (
            cc.kernel == "auto" and cfg.backend == "warp" and dev.type == "cuda"
        )
        self.controller = SubstepController(
            N, dev, self.params, K_P, K_D, self.tau_limit, self.ctrl_noise, use_warp, cc.warp_layout,
            cc.warp_block_dim,
        )  # fmt: skip
        self.sim.set_substep_hook(self.controller)
        self.reward_terms_active = cfg.rewards.active(cfg.is_hybrid)  # {name: RewardTerm} of this variant
        self.reward_names = tuple(self.reward_terms_active)
        self.termination_entries = cfg.terminations.early()  # BeyondMimic's early terminations
        self.termination_names = cfg.terminations.names()
        self.clip_stats = clip_stats_for(self)  # per-clip statistics of a set of 2+ clips (rl.clip_log)

        self._episode_length = torch.zeros(N, dtype=torch.long, device=dev)
        self.phase_s = torch.zeros(N, **f32)
        self.clip_idx = torch.zeros(N, dtype=torch.long, device=dev)  # the clip of the set each env tracks
        self.action = torch.zeros(N, self.num_actions, **f32)
        self.prev_action = torch.zeros(N, self.num_actions, **f32)
        self.xddot_sim = torch.zeros(N, 6, **f32)
        self.push_timer = torch.zeros(N, **f32)
        self.push_interval = torch.zeros(N, **f32)
        # (K, N) episode sums of the K reward terms, rows in ``reward_names`` order
        self.episode_sums = torch.zeros(len(self.reward_names), N, **f32)
        self._physics_failures = torch.zeros((), dtype=torch.long, device=dev)
        ci = cfg.terminations.check_interval
        self.check_interval = ci if ci is not None else (1 if dev.type == "cpu" else 50)
        self._num_steps = 0  # policy steps since construction (drives the health-check cadence)
        self._backend_failed = torch.zeros(N, dtype=torch.bool, device=dev)  # graph mode: next step fails
        self.ref_contact = torch.zeros(N, 2, **f32)  # reference contact labels at the current phase
        self.ref_joint_pos = torch.zeros(N, C.NUM_JOINTS, **f32)  # reference joints (fixed buffer)
        self.ref_xdot = torch.zeros(N, 6, **f32)  # reference trunk [v; omega], world (fixed buffer)
        oc = cfg.observations
        self.history = O.History(N, oc.history, obs_dim(oc.policy), dev)  # actor: noisy baseline frames
        # critic (Table I): noise-free baseline + privileged frames, stacked like the actor's
        self.critic_history = O.History(N, oc.history, obs_dim(oc.policy) + obs_dim(oc.critic), dev)
        self.noise_half_width = O.noise_half_width(oc.policy, dev)
        self.env_origin = torch.zeros(N, 3, **f32)

        if cfg.events.enabled:  # startup events (Table III): CoM offset, foot friction
            if cfg.events.com_offset > 0:
                E.randomize_com(self.sim, cfg.events, self.gen)
            if cfg.events.foot_friction is not None:
                E.randomize_friction(self.sim, cfg.events, self.gen)
        # the step core as it is captured: no host reads (no shortcuts, health check outside)
        self._graph_mode, self._graph = cfg.uses_cuda_graph, None
        self.ref: RefState = self.motion.sample(self.phase_s, self.clip_idx)
        self._start_all_episodes()
        if cfg.uses_cuda_graph:
            self._graph = StepGraph(self)

    # ------------------------------------------------------------------ VecEnv API
    def get_observations(self) -> TensorDict:
        return self._obs

    @property
    def episode_length_buf(self) -> torch.Tensor:
        """Policy steps since each env's reset ``(N,)`` long; assigning copies into the buffer
        (rsl-rl's ``init_at_random_ep_len`` assigns a new tensor; a captured step keeps reading
        the same one)."""
        return self._episode_length

    @episode_length_buf.setter
    def episode_length_buf(self, value: torch.Tensor) -> None:
        self._episode_length.copy_(torch.as_tensor(value, device=self.device))

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        check_actions(actions, self.num_envs, self.num_actions)
        with fp32_matmul_precision(tf32=False):  # the env's maths is IEEE fp32 (the networks may be TF32)
            if self._graph is None:
                self._step_core(actions)
            else:
                self._graph(actions)  # the first calls capture (under this setting), later ones replay
                if self._check_due():  # outside the graph: bad worlds fail in the next step
                    self._backend_failed[self._backend_check()] = True
        return self._outputs()

    def _step_core(self, actions: torch.Tensor) -> None:
        """Everything of one policy step that runs on the device, without host reads or Python
        state (``StepGraph`` captures exactly this); results in ``self._out``."""
        a = actions.to(self.device, torch.float32).clamp(-self.cfg.actions.clip, self.cfg.actions.clip)
        self.prev_action.copy_(self.action)
        self.action.copy_(a)
        c = self.controller
        cmd = process_actions(
            a,
            self.variant_spec,
            self.scales,
            self.sim.qpos[:, 3:7],
            self.ref_contact,
            (self.cfg.controller.fcs_w_contact, self.cfg.controller.fcs_w_swing),
            self.ref_joint_pos,
            self.ref_xdot,
        )
        c.cmd.q_cmd.copy_(cmd["q_cmd"])
        if self.cfg.is_hybrid:
            if "u_ref" in cmd:  # -RTC has no u_ref action (it stays 0 and has no cost weight)
                c.cmd.u_ref.copy_(cmd["u_ref"])
            c.cmd.w.copy_(cmd["w"])
            c.cmd.xdot_cmd.copy_(cmd["xdot_cmd"])
            if self.cfg.events.enabled:
                E.sample_controller_noise(self.ctrl_noise, self.cfg.events, self.gen)
        self.sim.step(self.cfg.decimation)
        # world-substeps of this step whose solver stopped at its iteration / line-search cap
        solver_caps = self.sim.solver_caps.sum(0).float()
        self.sim.solver_caps.zero_()

        self.episode_length_buf += 1
        self.phase_s += self.dt
        self._update_reference()
        if self.cfg.is_hybrid:
            xdot = torch.cat([self.sim.com_vel, self.sim.base_ang_vel_w], dim=-1)
            self.xddot_sim.copy_((xdot - c.xdot_prev) / self.cfg.physics_dt)

        failed = T.physics_failure(self.sim.qpos, self.sim.qvel, self.cfg.terminations.max_abs_qvel)
        if not self._graph_mode:  # eager: the host check amends this step (cpu: every step)
            if self._check_due():
                failed[self._backend_check()] = True
        else:  # graph: worlds the host check after the previous replay reported
            failed |= self._backend_failed
            self._backend_failed.zero_()
        term = self.termination_terms(failed)
        dur = self.motion.durations[self.clip_idx]  # each env's episode ends with its own clip
        time_outs = T.time_out(self.episode_length_buf, self.max_episode_length, self.phase_s, dur, self.dt)
        early = failed.clone()
        for name in self.termination_entries:
            early |= term[name]
        time_outs = time_outs & ~early
        dones = early | time_outs

        scale = self.dt if self.cfg.rewards.scale_by_dt else 1.0
        reward, terms = self.reward_terms(scale)
        reward = reward.masked_fill(failed, 0.0)
        values = torch.stack(list(terms.values())).masked_fill_(failed, 0.0)  # (K, N), K = reward terms
        self.episode_sums += values
        term["time_out"] = time_outs
        term["physics_failure"] = failed
        self._physics_failures += failed.sum()
        self.sampler.update(self.phase_s, early, self.clip_idx)
        stats = self._episode_stats(dones, term, values)  # device vector, read on the host in _outputs
        self._reset_masked(dones, pushes=True)
        self._log_names = [f"Reward/{k}" for k in terms] + [
            "Metrics/physics_failures_total", "Metrics/sampling_entropy"
        ] + [f"{SOLVER_CAPS_KEY}_{k}" for k in self.sim.solver_cap_kinds]  # fmt: skip
        counters = [self._physics_failures.float().view(1), self.sampler.entropy().view(1), solver_caps]
        log_vec = torch.cat([values.mean(1), *counters])
        policy, critic = self._compute_obs()
        self._out = {"policy": policy, "critic": critic, "reward": reward, "dones": dones,
                     "time_outs": time_outs, "log": log_vec, "stats": stats}  # fmt: skip

    def _check_due(self) -> bool:
        """Whether this step runs the host-side ``sim.check()`` (every ``check_interval`` steps)."""
        due = self._num_steps % self.check_interval == 0
        self._num_steps += 1
        return due

    def _backend_check(self) -> torch.Tensor:
        """``sim.check()``: raises SimOverflowError on buffer overflow; ids of bad worlds on the device."""
        return self.sim.check().to(self.device)

    def _outputs(self) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        """The step's results; copies when a graph replay will overwrite them (graph mode)."""
        o, graph = self._out, self._graph is not None
        keep = (lambda t: t.clone()) if graph else (lambda t: t)
        self._obs = TensorDict(  # both groups are views of history buffers the next step rewrites
            {"policy": o["policy"].clone(), "critic": o["critic"].clone()}, batch_size=[self.num_envs]
        )
        log_vec = keep(o["log"])
        log: dict[str, float | torch.Tensor] = {k: log_vec[i] for i, k in enumerate(self._log_names)}
        log.update(self._episode_log(o["stats"]))  # the step's one device -> host copy
        extras = {"time_outs": keep(o["time_outs"]), "log": log}
        return self._obs, keep(o["reward"]), keep(o["dones"]), extras

    # ------------------------------------------------------------------ pieces
    def _update_reference(self) -> None:
        self.ref = self.motion.sample(self.phase_s, self.clip_idx)
        self.ref_contact.copy_(self.ref.contact)  # read by the next step's FCS contact states
        self.ref_joint_pos.copy_(self.ref.joint_pos)  # and its q_cmd base (joint_pos_base "reference")
        if self.scales.xdot_from_reference:  # and its xdot_cmd base (xdot_base "reference")
            self.ref_xdot[:, :3].copy_(self.ref.body_lin_vel_w[:, 0])
            self.ref_xdot[:, 3:].copy_(self.ref.body_ang_vel_w[:, 0])
        self.ref_body_pos_rel, self.ref_body_quat_rel = relative_reference_bodies(
            self.ref.body_pos_w, self.ref.body_quat_w, self.sim.body_pos_w[:, 0], self.sim.body_quat_w[:, 0]
        )

    @property
    def physics_failures(self) -> int:
        """Physics failures since construction (reads a device counter: a host sync)."""
        return int(self._physics_failures)

    def _episode_stats(self, dones: torch.Tensor, term: dict[str, torch.Tensor], values=None) -> torch.Tensor:
        """[#done, sum over done envs of each episode reward sum, #done per termination] (+ a set's
        per-clip statistics, ``ClipStats.step_vector``): one fixed-shape device vector (the episode
        logs of ``step``) built without a host sync; ``values (K, N)`` the step's reward terms."""
        d = dones.float()
        ended = torch.stack([term[k] for k in self.termination_names]) & dones  # (K, N)
        parts = [d.sum().view(1), self.episode_sums @ d, ended.float().sum(1)]
        if self.clip_stats is not None:
            parts.append(self.clip_stats.step_vector(self, dones, term["time_out"], values))
        return torch.cat(parts)

    def _episode_log(self, stats: torch.Tensor) -> dict[str, float]:
        """Host copy of ``_episode_stats``: ``Episode_Reward/*`` (mean episode sum of the envs done
        this step / max episode length in s) and ``Episode_Termination/*`` (counts), only on steps
        where some env finished (as Isaac Lab logs them)."""
        v = stats.tolist()
        nr = len(self.reward_names)
        if self.clip_stats is not None:  # host sums of the per-clip part (rl.clip_log reads them)
            self.clip_stats.accumulate(v[1 + nr + len(self.termination_names) :])
        n = v[0]
        if n == 0:
            return {}
        out = {f"Episode_Reward/{k}": v[1 + i] / n / self.cfg.terminations.max_episode_s
               for i, k in enumerate(self.reward_names)}  # fmt: skip
        out.update({f"Episode_Termination/{k}": v[1 + nr + i] for i, k in enumerate(self.termination_names)})
        return out

    def reward_terms(self, scale: float = 1.0) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """Weighted reward terms of the current state (times ``scale``; ``step`` uses the dt)."""
        return R.compute_rewards(self, self.reward_terms_active, scale)

    def refresh_reference(self) -> None:
        """Recompute the reference at the current phases (after an external ``sim.reset``)."""
        self._update_reference()

    def termination_terms(self, failed: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
        """Early-termination flags of the current state (all False when disabled)."""
        if failed is None:
            failed = torch.zeros(self.num_envs, dtype=torch.bool, device=self.device)
        if not self.cfg.terminations.enabled:
            return {name: torch.zeros_like(failed) for name in self.termination_entries}
        return {name: t.func(self, **t.params) & ~failed for name, t in self.termination_entries.items()}

    def _reset_masked(self, done: torch.Tensor, pushes: bool) -> None:
        """Reset the envs where ``done (N,)`` is True, then (``pushes``) push those due, with fixed
        shapes and one device-side ``sim.reset_masked`` (no host sync): reset states are drawn for
        all envs and selected by the mask. Pushes (Table III) follow the resets as before: the
        push timer of a reset env restarts, and a due env gets the push velocity on top of its
        (possibly just reset) state."""
        N, dev, ev = self.num_envs, self.device, self.cfg.events
        # eager on the cpu a host read is free: skip drawing reset states when no env is done
        host = dev.type == "cpu" and not self._graph_mode
        any_done = not host or bool(done.any())
        qpos, qvel = self.sim.qpos, self.sim.qvel
        if any_done:
            c0, t0 = self.sampler.draw(N)  # (clip, phase) per env; command.fixed_start_phase: that phase
            torch.where(done, t0, self.phase_s, out=self.phase_s)
            torch.where(done, c0, self.clip_idx, out=self.clip_idx)
            q0, v0 = E.reset_state(self.motion.sample(t0, c0), ev, self.joint_range, self.gen)
            m1 = done[:, None]
            qpos, qvel = torch.where(m1, q0, qpos), torch.where(m1, v0, qvel)
            self.episode_length_buf.masked_fill_(done, 0)
            for t in (self.action, self.prev_action, self.xddot_sim):
                t.masked_fill_(m1, 0.0)
            self.controller.reset_outputs(done)
            self.episode_sums.masked_fill_(done, 0.0)
            self.push_timer.masked_fill_(done, 0.0)
            interval = E.sample_push_interval(ev, N, dev, self.gen)
            torch.where(done, interval, self.push_interval, out=self.push_interval)
        mask = done
        if pushes and ev.enabled:
            self.push_timer += self.dt
            due = self.push_timer >= self.push_interval
            if not host or bool(due.any()):
                qvel = torch.where(due[:, None], E.push_qvel(qvel, ev, self.gen), qvel)
                self.push_timer.masked_fill_(due, 0.0)
                interval = E.sample_push_interval(ev, N, dev, self.gen)
                torch.where(due, interval, self.push_interval, out=self.push_interval)
                mask = done | due
        self.sim.reset_masked(mask, qpos.clone() if qpos is self.sim.qpos else qpos,
                              qvel.clone() if qvel is self.sim.qvel else qvel)  # fmt: skip
        if any_done:
            self._update_reference()
            clean, critic = self._clean_frames()
            self.history.fill_masked(done, clean)
            self.critic_history.fill_masked(done, critic)

    def _compute_obs(self) -> tuple[torch.Tensor, torch.Tensor]:
        """(policy, critic) observations, views of the two history buffers: the actor's baseline
        frames with Table III's noise, the critic's noise-free baseline + privileged frames."""
        clean, critic = self._clean_frames()
        noisy = clean
        if self.cfg.observations.noise and self.cfg.events.enabled:
            noisy = O.add_uniform_noise(clean, self.noise_half_width, self.gen)
        self.history.push(noisy)
        self.critic_history.push(critic)
        return self.history.flat(), self.critic_history.flat()

    def _clean_frames(self) -> tuple[torch.Tensor, torch.Tensor]:
        """The current noise-free actor frame and the critic frame (that frame + privileged terms)."""
        oc = self.cfg.observations
        clean = O.frame(self, oc.policy)
        return clean, torch.cat([clean, O.frame(self, oc.critic)], dim=-1)

    # ------------------------------------------------------------------ exporter / checkpoints
    def layout(self) -> dict:
        """Action / observation layout for ONNX metadata (:func:`layout.env_layout`)."""
        return env_layout(self)

    def state_dict(self) -> dict:
        """Training state beyond the networks that a checkpoint keeps: the adaptive sampler's."""
        return {"sampler": self.sampler.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        """Restore the sampler's statistics; redraw the episodes construction drew from it empty."""
        self.sampler.load_state_dict(state["sampler"])
        self._start_all_episodes()

    def _start_all_episodes(self) -> None:
        """Reset every env to a start drawn from the sampler and make its first observation."""
        N = self.num_envs
        self._reset_masked(torch.ones(N, dtype=torch.bool, device=self.device), pushes=False)
        policy, critic = self._compute_obs()
        self._obs = TensorDict({"policy": policy.clone(), "critic": critic}, batch_size=[N])

    def close(self) -> None:
        self.sim.set_substep_hook(None)
