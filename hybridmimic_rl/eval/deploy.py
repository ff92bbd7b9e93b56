"""Single-robot deploy loop on CPU: MuJoCo C physics, ONNX policy, numpy centroidal controller.

Reads only what a deployer has: the exported ``policy.onnx`` + ``policy.json`` (metadata, see
:func:`hybridmimic_rl.rl.export.deploy_metadata`) and a motion clip. Per physics step (dt from the
metadata, 500 Hz, or ``DeployCfg.physics_dt``)::

    [push?] → mj_step1 → [controller tick?] u_FF = centroidal_np(state, command, params)
            → u = clip(u_FF + K_P (q_cmd - q) - K_D qd, ±tau_limit)  (eqs. 5-7)  → mj_step2

and every policy step (50 Hz) the policy reads the observation (Table I, history 4, the env's
frame layout) and sets q_cmd, u_ref, w, xdot_cmd (rotated from the heading frame to the world
once per policy step, as in training). The action layout is the metadata's (any action count).

Controller rate: ``controller_hz`` (default 500 = every physics step, as in training; 350 as on
the paper's hardware, Sec. V-C). The centroidal controller ticks at ``t_k = k / controller_hz``:
at the first physics step at or after a tick it recomputes u_FF (and F*) from the current state;
in between u_FF is held (zero-order hold). PD torques are recomputed every physics step.

Controller model (``model``): ``"mujoco"`` reads J, H, r, m, I_c, xdot from the simulated
MjModel/MjData (``controller_inputs_mjc``: the controller knows the simulated robot exactly);
``"kinematic"`` computes them as a real robot must, with
:class:`~hybridmimic_rl.control.robot_model.KinematicRobotModel` of ``controller_model_path``
(the nominal MJCF) from the measured state only (joint encoders, IMU orientation, base velocity:
``state_from_qpos_qvel(qpos, qvel)``). On the nominal robot both agree to float64 round-off.

Latency (``obs_delay_steps``, ``action_delay_steps``, in physics steps): the policy's sensor terms
come from the state ``obs_delay_steps`` steps old (the reference terms use the robot's own clock,
not delayed); a command decoded at physics step s takes effect at ``s + action_delay_steps``.
Before the first command arrives the first one is applied: the robot holds the initial reference
state before the clip starts, so a policy started earlier would have output the same command.
Pushes (``pushes``: ``(time s, dqvel[6])``): added to the free joint's velocity (``qvel[0:6]``:
world linear, trunk-frame angular, as training's ``push_qvel``) before the first physics step at
or after ``time``.
"""

from __future__ import annotations

import contextlib
import math
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from hybridmimic_rl.control import ControllerCommand, ControllerState, centroidal_np, controller_inputs_mjc
from hybridmimic_rl.control import pd_torque as pd_torque
from hybridmimic_rl.eval.deploy_io import (
    ClipSampler,
    controller_params,
    decode_action,
    fcs_schedule,
    foot_vertical_grf,
    initial_state,
    observation_frame,
)
from hybridmimic_rl.eval.metrics import BaseTrajectory
from hybridmimic_rl.sim.base import build_index
from robots.t1.constants import T1_XML

__all__ = [
    "MODELS", "ClipSampler", "DeployCfg", "DeployResult", "decode_action", "observation_frame", "run_deploy",
]  # fmt: skip

MODELS = ("mujoco", "kinematic")


@dataclass
class DeployCfg:
    controller_hz: float = 500.0
    steps: int | None = None  # policy steps; None → the clip's duration
    model_path: str | Path = T1_XML  # the simulated robot
    start_time: float = 0.0  # clip phase (s) of the initial state
    model: str = "mujoco"  # where the controller's model terms come from: MODELS
    controller_model_path: str | Path = T1_XML  # MJCF of the kinematic model (model="kinematic")
    physics_dt: float | None = None  # None: the metadata's physics_dt
    obs_delay_steps: int = 0
    action_delay_steps: int = 0
    pushes: tuple[tuple[float, tuple[float, ...]], ...] = ()
    record_physics: bool = False  # per-physics-step logs in DeployResult.physics

    def validate(self) -> None:
        if not (self.controller_hz > 0 and math.isfinite(self.controller_hz)):
            raise ValueError(f"DeployCfg.controller_hz must be > 0, got {self.controller_hz}")
        if self.model not in MODELS:
            raise ValueError(f"DeployCfg.model must be one of {MODELS}, got {self.model!r}")
        if self.physics_dt is not None and not self.physics_dt > 0:
            raise ValueError(f"DeployCfg.physics_dt must be > 0, got {self.physics_dt}")
        for name in ("obs_delay_steps", "action_delay_steps"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 0:
                raise ValueError(f"DeployCfg.{name} must be an int >= 0, got {v!r}")
        for t, dv in self.pushes:
            if len(dv) != 6 or not (math.isfinite(t) and all(math.isfinite(x) for x in dv)):
                raise ValueError(f"DeployCfg.pushes: need (time, 6 finite values), got {(t, dv)}")


@dataclass
class DeployResult:
    time: np.ndarray  # (T,) s, policy-step instants
    base: BaseTrajectory
    ref_base: BaseTrajectory
    logs: dict[str, np.ndarray] = field(default_factory=dict)  # per policy step
    controller_ticks: int = 0
    physics_steps: int = 0
    physics_dt: float = 0.0
    decimation: int = 0
    pushes_applied: list[tuple[int, float]] = field(default_factory=list)  # (physics step, time s)
    # per physics step s (record_physics): "time" s*dt, "qpos"/"qvel" the state the step starts
    # from (after a push), "q_cmd"/"u_ref"/"w"/"xdot_cmd" the command in effect, "u_ff", "F_star", "u" (ctrl),
    # "tau" (applied joint torque qfrc_actuator[6:], motor strength included), "grf_z" (2,) MuJoCo
    # vertical floor force per foot, "ref_contact" (2,) the reference contact the loop uses (FCS
    # variants: their fixed schedule, the reference foot height; the others: the clip's labels)
    physics: dict[str, np.ndarray] = field(default_factory=dict)


@contextlib.contextmanager
def _torch_threads(n: int | None) -> Iterator[None]:
    """One torch thread for the one-robot kinematic model (docs/ROBOT.md), restored afterwards."""
    if n is None:
        yield
        return
    import torch

    old = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(old)


def controller_state_fn(
    cfg: DeployCfg, model: mujoco.MjModel, data: mujoco.MjData
) -> Callable[[], ControllerState]:
    """The controller's model terms of the current state (after mj_step1), from ``cfg.model``."""
    if cfg.model == "mujoco":
        return lambda: controller_inputs_mjc(model, data)
    import torch

    from hybridmimic_rl.control.robot_model import KinematicRobotModel, state_from_qpos_qvel

    km = KinematicRobotModel(cfg.controller_model_path, dtype=torch.float64)
    return lambda: km.controller_inputs(**state_from_qpos_qvel(data.qpos, data.qvel))


def physics_decimation(policy_dt: float, dt: float) -> int:
    dec = round(policy_dt / dt)
    if dec < 1 or abs(dec * dt - policy_dt) > 1e-9:
        raise ValueError(f"deploy: physics dt {dt} s does not divide the policy step {policy_dt} s")
    return dec


# ------------------------------------------------------------------ the loop
def run_deploy(
    onnx_path: str | Path, meta_path: str | Path, clip, cfg: DeployCfg | None = None
) -> DeployResult:
    """Run the exported policy on MuJoCo C; returns base trajectories (robot and reference) + logs."""
    import onnxruntime as ort

    from hybridmimic_rl.rl.export import load_metadata

    cfg = cfg or DeployCfg()
    cfg.validate()
    meta = load_metadata(meta_path)
    model = mujoco.MjModel.from_xml_path(str(cfg.model_path))
    names = [model.joint(j).name for j in range(1, model.njnt)]
    if names != list(meta["joint_names"]):
        raise ValueError(f"deploy: model joints {names} differ from the metadata's {meta['joint_names']}")
    policy_dt = float(meta["physics_dt"]) * int(meta["decimation"])
    dt = float(cfg.physics_dt) if cfg.physics_dt is not None else float(meta["physics_dt"])
    dec = physics_decimation(policy_dt, dt)
    model.opt.timestep = dt
    data = mujoco.MjData(model)
    idx = build_index(model)
    sess = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    sampler = ClipSampler(clip, fcs_schedule(meta, clip))
    n_policy = cfg.steps if cfg.steps is not None else int((sampler.duration - cfg.start_time) / policy_dt)
    hybrid = meta["controller"] is not None
    params = controller_params(meta) if hybrid else None
    with _torch_threads(1 if hybrid and cfg.model == "kinematic" else None):
        state_fn = controller_state_fn(cfg, model, data) if hybrid else None
        return _rollout(cfg, meta, model, data, idx, sess, sampler, n_policy, dt, dec, params, state_fn)


def _rollout(cfg, meta, model, data, idx, sess, sampler, n_policy, dt, dec, params, state_fn) -> DeployResult:
    """The loop of the module docstring (arguments prepared by :func:`run_deploy`)."""
    kp, kd, tau = np.asarray(meta["kp"]), np.asarray(meta["kd"]), np.asarray(meta["torque_limit"])
    hybrid = params is not None
    ref = sampler(cfg.start_time)
    data.qpos[:], data.qvel[:] = initial_state(model, ref)
    mujoco.mj_forward(model, data)
    hist_len = int(meta["observation"]["history"])
    # measured states, newest last; the oldest is the one the policy sees (the robot held still before)
    past: deque = deque([(data.qpos.copy(), data.qvel.copy())], maxlen=cfg.obs_delay_steps + 1)
    frame = observation_frame(meta, ref, *past[0])
    history = np.repeat(frame[None], hist_len, axis=0)
    pending: deque = deque()  # (physics step it takes effect, command)
    pushes = sorted(((float(t), np.asarray(dv, float)) for t, dv in cfg.pushes), key=lambda p: p[0])
    push_i, applied_pushes = 0, []

    n = len(kp)
    u_ff, F_star, cmd_now = np.zeros(n), np.zeros((2, 6)), None
    ctrl_period = 1.0 / cfg.controller_hz
    next_tick, ticks, phys = 0.0, 0, 0
    keys = ("time", "pos", "quat", "lin_vel", "ang_vel", "rpos", "rquat", "rlin", "rang",
            "u_ff", "u", "u_ref", "w", "F_star", "q", "obs", "action")  # fmt: skip
    rec: dict[str, list] = {k: [] for k in keys}
    pkeys = ("time", "qpos", "qvel", "q_cmd", "u_ref", "w", "xdot_cmd", "u_ff", "F_star", "u", "tau", "grf_z",
             "ref_contact")  # fmt: skip
    prec: dict[str, list] = {k: [] for k in pkeys} if cfg.record_physics else {}
    for k in range(n_policy):
        t = cfg.start_time + k * dt * dec
        ref = sampler(t)
        obs = history.reshape(1, -1).astype(np.float32)
        a = sess.run(["actions"], {"obs": obs})[0][0]
        if not np.all(np.isfinite(a)):
            raise FloatingPointError(f"deploy: policy output is not finite at policy step {k}: {a}")
        ref_xdot = np.concatenate([ref["base_lin_vel"], ref["base_ang_vel"]])
        cmd = decode_action(meta, a, data.qpos[3:7].copy(), ref["contact"], ref["joint_pos"], ref_xdot)
        pending.append((phys + cfg.action_delay_steps, cmd))
        for _ in range(dec):
            while pending and pending[0][0] <= phys:
                cmd_now = pending.popleft()[1]
            if cmd_now is None:  # nothing arrived yet: the first command (see the module docstring)
                cmd_now = pending[0][1]
            sim_t = phys * dt
            while push_i < len(pushes) and pushes[push_i][0] <= sim_t + 1e-9:
                data.qvel[:6] += pushes[push_i][1]
                applied_pushes.append((phys, sim_t))
                push_i += 1
            mujoco.mj_step1(model, data)
            if hybrid and sim_t + 1e-9 >= next_tick:
                out = centroidal_np(state_fn(), ControllerCommand.from_dict(cmd_now), params)
                u_ff, F_star = out.u_ff, out.F_star
                ticks += 1
                while next_tick <= sim_t + 1e-9:
                    next_tick += ctrl_period
            u = pd_torque(cmd_now["q_cmd"], data.qpos[7:], data.qvel[6:], kp, kd) + (u_ff if hybrid else 0.0)
            u = np.clip(u, -tau, tau)
            data.ctrl[:] = u
            if cfg.record_physics:
                row = {"time": sim_t, "qpos": data.qpos, "qvel": data.qvel, "u": u, "u_ff": u_ff}
                row["F_star"], row["ref_contact"] = F_star, sampler(cfg.start_time + sim_t)["contact"]
                for key, d in (("q_cmd", n), ("u_ref", n), ("w", 2), ("xdot_cmd", 6)):
                    row[key] = cmd_now.get(key, np.zeros(d))
                for key, val in row.items():
                    prec[key].append(np.array(val, dtype=np.float64, copy=True))
            mujoco.mj_step2(model, data)
            if cfg.record_physics:
                prec["tau"].append(data.qfrc_actuator[6:].copy())
                prec["grf_z"].append(foot_vertical_grf(model, data, idx.floor_geom, idx.foot_bodies))
            phys += 1
            past.append((data.qpos.copy(), data.qvel.copy()))
        if not (np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))):
            raise FloatingPointError(f"deploy: simulation state became non-finite at policy step {k}")
        t_next = t + dt * dec
        ref_next = sampler(t_next)
        history = np.concatenate([history[1:], observation_frame(meta, ref_next, *past[0])[None]])
        R = data.xmat[1].reshape(3, 3)
        for key, val in (
            ("time", t_next), ("pos", data.qpos[:3]), ("quat", data.qpos[3:7]), ("lin_vel", data.qvel[:3]),
            ("ang_vel", R @ data.qvel[3:6]), ("rpos", ref_next["base_pos"]), ("rquat", ref_next["base_quat"]),
            ("rlin", ref_next["base_lin_vel"]), ("rang", ref_next["base_ang_vel"]), ("u_ff", u_ff), ("u", u),
            ("q", data.qpos[7:]), ("u_ref", cmd_now.get("u_ref", np.zeros(n))),
            ("w", cmd_now.get("w", np.zeros(2))), ("F_star", F_star), ("obs", obs[0]), ("action", a),
        ):  # fmt: skip
            rec[key].append(np.array(val, dtype=np.float64, copy=True))
    arr = {k: np.asarray(v) for k, v in rec.items()}
    return DeployResult(
        time=arr["time"],
        base=BaseTrajectory(arr["pos"], arr["quat"], arr["lin_vel"], arr["ang_vel"]),
        ref_base=BaseTrajectory(arr["rpos"], arr["rquat"], arr["rlin"], arr["rang"]),
        logs={k: arr[k] for k in ("u_ff", "u", "u_ref", "w", "F_star", "q", "obs", "action")},
        controller_ticks=ticks,
        physics_steps=phys,
        physics_dt=dt,
        decimation=dec,
        pushes_applied=applied_pushes,
        physics={k: np.asarray(v) for k, v in prec.items()},
    )
