"""Single-robot deploy loop on CPU: MuJoCo C physics, ONNX policy, numpy centroidal controller.

Reads only what a deployer has: the exported ``policy.onnx`` + ``policy.json`` (metadata, see
:func:`hybridmimic_rl.rl.export.deploy_metadata`) and a motion clip. Per physics step (dt from the
metadata, 500 Hz)::

    mj_step1 → [controller tick?] u_FF = centroidal_np(state, command, params)
             → u = clip(u_FF + K_P (q_cmd - q) - K_D qd, ±tau_limit)  (eqs. 5-7)  → mj_step2

and every ``decimation`` steps (50 Hz) the policy reads the observation (Table I, history 4, the
env's frame layout) and sets q_cmd, u_ref, w, xdot_cmd (rotated from the heading frame to the world
once per policy step, as in training).

Controller rate: ``controller_hz`` (default 500 = every physics step, as in training; 350 as on
the paper's hardware). The centroidal controller ticks at ``t_k = k / controller_hz``: at the first
physics step at or after a tick it recomputes u_FF (and F*) from the current state; in between
u_FF is held (zero-order hold). PD torques are recomputed every physics step (motor-level loop).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from hybridmimic_rl.control import (
    CentroidalParams,
    ControllerCommand,
    centroidal_np,
    controller_inputs_mjc,
    pd_torque,
)
from hybridmimic_rl.eval.metrics import BaseTrajectory
from hybridmimic_rl.math.quat_np import quat_apply, quat_apply_inverse, yaw_quat
from robots.t1.constants import T1_XML


@dataclass
class DeployCfg:
    controller_hz: float = 500.0
    steps: int | None = None  # policy steps; None → the clip's duration
    model_path: str | Path = T1_XML
    start_time: float = 0.0  # clip phase (s) of the initial state


@dataclass
class DeployResult:
    time: np.ndarray  # (T,) s, policy-step instants
    base: BaseTrajectory
    ref_base: BaseTrajectory
    logs: dict[str, np.ndarray] = field(default_factory=dict)  # per policy step
    controller_ticks: int = 0
    physics_steps: int = 0


class ClipSampler:
    """Reference at time t (linear interpolation; quaternions nlerp); holds the last frame."""

    def __init__(self, clip) -> None:
        self.fps = float(clip.fps)
        self.jp, self.jv = np.asarray(clip.joint_pos, float), np.asarray(clip.joint_vel, float)
        self.bp, self.bq = np.asarray(clip.body_pos_w, float)[:, 0], np.asarray(clip.body_quat_w, float)[:, 0]
        self.bv, self.bw = (
            np.asarray(clip.body_lin_vel_w, float)[:, 0],
            np.asarray(clip.body_ang_vel_w, float)[:, 0],
        )
        self.contact = np.asarray(clip.contact, float)
        self.T = self.jp.shape[0]
        self.duration = (self.T - 1) / self.fps

    def _idx(self, t: float) -> tuple[int, int, float]:
        x = min(max(t * self.fps, 0.0), self.T - 1.0)
        i = int(math.floor(x))
        j = min(i + 1, self.T - 1)
        return i, j, x - i

    def __call__(self, t: float) -> dict[str, np.ndarray]:
        i, j, a = self._idx(t)

        def lerp(arr: np.ndarray) -> np.ndarray:
            return (1 - a) * arr[i] + a * arr[j]

        qj = self.bq[j] if np.dot(self.bq[i], self.bq[j]) >= 0 else -self.bq[j]
        q = (1 - a) * self.bq[i] + a * qj
        return {
            "joint_pos": lerp(self.jp),
            "joint_vel": lerp(self.jv),
            "base_pos": lerp(self.bp),
            "base_quat": q / np.linalg.norm(q),
            "base_lin_vel": lerp(self.bv),
            "base_ang_vel": lerp(self.bw),
            "contact": self.contact[i if a < 0.5 else j],
        }


# ------------------------------------------------------------------ policy I/O (metadata-driven)
def observation_frame(meta: dict, ref: dict, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    """One actor frame in the metadata's term order (the env's Table I layout, noise-free)."""
    q0 = np.asarray(meta["default_joint_pos"])
    terms = {
        "q_ref": ref["joint_pos"] - q0,
        "qd_ref": ref["joint_vel"],
        "base_lin_vel_b": quat_apply_inverse(qpos[3:7], qvel[:3]),
        "base_ang_vel_b": qvel[3:6],
        "q": qpos[7:] - q0,
        "qd": qvel[6:],
    }
    parts = []
    for name, dim in meta["observation"]["frame_terms"]:
        if name not in terms:
            raise ValueError(
                f"deploy: observation term {name!r} of the metadata is not known to the deploy loop"
            )
        if terms[name].shape != (dim,):
            raise ValueError(f"deploy: term {name!r} has {terms[name].shape[0]} values, metadata says {dim}")
        parts.append(terms[name])
    return np.concatenate(parts)


def decode_action(meta: dict, a: np.ndarray, base_quat: np.ndarray, ref_contact: np.ndarray) -> dict:
    """Raw action → q_cmd, u_ref, w, xdot_cmd (world), as the env's ``process_actions``."""
    act = meta["action"]
    a = np.clip(np.asarray(a, dtype=np.float64), -act["clip"], act["clip"])
    out, i = {}, 0
    for name, d in act["layout"]:
        out["raw_" + name] = a[i : i + d]
        i += d
    q0, tau = np.asarray(meta["default_joint_pos"]), np.asarray(meta["torque_limit"])
    res = {"q_cmd": q0 + np.asarray(act["joint_pos_scale"]) * out["raw_q_cmd"]}
    if meta["controller"] is None:
        return res
    n = len(q0)
    res["u_ref"] = act["u_ref_scale"] * tau * out["raw_u_ref"] if "raw_u_ref" in out else np.zeros(n)
    if "raw_w" in out:
        res["w"] = act["w_scale"] * out["raw_w"] + act["w_offset"]
    else:
        c = meta["controller"]
        res["w"] = np.where(ref_contact > 0.5, c["fcs_w_contact"], c["fcs_w_swing"])
    x = out["raw_xdot_cmd"] * np.array([act["xdot_lin_scale"]] * 3 + [act["xdot_ang_scale"]] * 3)
    heading = yaw_quat(base_quat)
    res["xdot_cmd"] = np.concatenate([quat_apply(heading, x[:3]), quat_apply(heading, x[3:])])
    return res


def controller_params(meta: dict) -> CentroidalParams:
    """The controller gains of the deploy metadata (``meta["controller"]``, with ``use_rtc``)."""
    return CentroidalParams.from_cfg(meta["controller"])


def initial_state(model: mujoco.MjModel, ref: dict) -> tuple[np.ndarray, np.ndarray]:
    qpos = np.concatenate([ref["base_pos"], ref["base_quat"], ref["joint_pos"]])
    w_body = quat_apply_inverse(ref["base_quat"], ref["base_ang_vel"])  # MuJoCo: free-joint omega, body frame
    qvel = np.concatenate([ref["base_lin_vel"], w_body, ref["joint_vel"]])
    if qpos.shape != (model.nq,) or qvel.shape != (model.nv,):
        raise ValueError(f"deploy: reference state sizes {qpos.shape}/{qvel.shape} differ from the model's")
    return qpos, qvel


# ------------------------------------------------------------------ the loop
def run_deploy(
    onnx_path: str | Path, meta_path: str | Path, clip, cfg: DeployCfg | None = None
) -> DeployResult:
    """Run the exported policy on MuJoCo C; returns base trajectories (robot and reference) + logs."""
    import onnxruntime as ort

    from hybridmimic_rl.rl.export import load_metadata

    cfg = cfg or DeployCfg()
    meta = load_metadata(meta_path)
    if cfg.controller_hz <= 0:
        raise ValueError(f"DeployCfg.controller_hz must be > 0, got {cfg.controller_hz}")
    model = mujoco.MjModel.from_xml_path(str(cfg.model_path))
    names = [model.joint(j).name for j in range(1, model.njnt)]
    if names != list(meta["joint_names"]):
        raise ValueError(f"deploy: model joints {names} differ from the metadata's {meta['joint_names']}")
    dt, dec = float(meta["physics_dt"]), int(meta["decimation"])
    model.opt.timestep = dt
    data = mujoco.MjData(model)
    sess = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    sampler = ClipSampler(clip)
    n_policy = cfg.steps if cfg.steps is not None else int((sampler.duration - cfg.start_time) / (dt * dec))
    kp, kd = np.asarray(meta["kp"]), np.asarray(meta["kd"])
    tau = np.asarray(meta["torque_limit"])
    hybrid = meta["controller"] is not None
    params = controller_params(meta) if hybrid else None

    ref = sampler(cfg.start_time)
    data.qpos[:], data.qvel[:] = initial_state(model, ref)
    mujoco.mj_forward(model, data)
    hist_len = int(meta["observation"]["history"])
    frame = observation_frame(meta, ref, data.qpos, data.qvel)
    history = np.repeat(frame[None], hist_len, axis=0)

    n = len(kp)
    u_ff = np.zeros(n)
    F_star = np.zeros((2, 6))
    ctrl_period = 1.0 / cfg.controller_hz
    next_tick, ticks, phys = 0.0, 0, 0
    rec: dict[str, list] = {
        k: []
        for k in (
            "time",
            "pos",
            "quat",
            "lin_vel",
            "ang_vel",
            "rpos",
            "rquat",
            "rlin",
            "rang",
            "u_ff",
            "u",
            "u_ref",
            "w",
            "F_star",
            "q",
        )
    }
    for k in range(n_policy):
        t = cfg.start_time + k * dt * dec
        ref = sampler(t)
        obs = history.reshape(1, -1).astype(np.float32)
        a = sess.run(["actions"], {"obs": obs})[0][0]
        if not np.all(np.isfinite(a)):
            raise FloatingPointError(f"deploy: policy output is not finite at policy step {k}: {a}")
        cmd = decode_action(meta, a, data.qpos[3:7].copy(), ref["contact"])
        for _ in range(dec):
            mujoco.mj_step1(model, data)
            sim_t = phys * dt
            if hybrid and sim_t + 1e-9 >= next_tick:
                state = controller_inputs_mjc(model, data)
                out = centroidal_np(state, ControllerCommand.from_dict(cmd), params)
                u_ff, F_star = out.u_ff, out.F_star
                ticks += 1
                while next_tick <= sim_t + 1e-9:
                    next_tick += ctrl_period
            u = pd_torque(cmd["q_cmd"], data.qpos[7:], data.qvel[6:], kp, kd) + (u_ff if hybrid else 0.0)
            u = np.clip(u, -tau, tau)
            data.ctrl[:] = u
            mujoco.mj_step2(model, data)
            phys += 1
        if not (np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))):
            raise FloatingPointError(f"deploy: simulation state became non-finite at policy step {k}")
        t_next = t + dt * dec
        ref_next = sampler(t_next)
        history = np.concatenate([history[1:], observation_frame(meta, ref_next, data.qpos, data.qvel)[None]])
        R = data.xmat[1].reshape(3, 3)
        for key, val in (
            ("time", t_next),
            ("pos", data.qpos[:3]),
            ("quat", data.qpos[3:7]),
            ("lin_vel", data.qvel[:3]),
            ("ang_vel", R @ data.qvel[3:6]),
            ("rpos", ref_next["base_pos"]),
            ("rquat", ref_next["base_quat"]),
            ("rlin", ref_next["base_lin_vel"]),
            ("rang", ref_next["base_ang_vel"]),
            ("u_ff", u_ff),
            ("u", u),
            ("q", data.qpos[7:]),
            ("u_ref", cmd.get("u_ref", np.zeros(n))),
            ("w", cmd.get("w", np.zeros(2))),
            ("F_star", F_star),
        ):
            rec[key].append(np.array(val, dtype=np.float64, copy=True))
    arr = {k: np.asarray(v) for k, v in rec.items()}
    return DeployResult(
        time=arr["time"],
        base=BaseTrajectory(arr["pos"], arr["quat"], arr["lin_vel"], arr["ang_vel"]),
        ref_base=BaseTrajectory(arr["rpos"], arr["rquat"], arr["rlin"], arr["rang"]),
        logs={k: arr[k] for k in ("u_ff", "u", "u_ref", "w", "F_star", "q")},
        controller_ticks=ticks,
        physics_steps=phys,
    )
