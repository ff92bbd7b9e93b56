"""Deploy-side I/O of one robot, from the exported metadata only (no env, no torch): the reference
sampler, the actor observation frame (paper Table I), the action decoding (the env's
``process_actions``: q_cmd, u_ref, w, xdot_cmd, eqs. 5-11), the initial state and the measured
foot-floor contact forces (MuJoCo C, as the training backend's ``foot_wrench``).

Every layout is read from the metadata (``meta["action"]["layout"]``,
``meta["observation"]["frame_terms"]``): nothing here assumes an action or observation count.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from hybridmimic_rl.control import CentroidalParams
from hybridmimic_rl.math.quat_np import quat_apply, quat_apply_inverse, yaw_quat


def fcs_schedule(meta: dict, clip) -> np.ndarray | None:
    """The fixed contact schedule an FCS policy was trained with (reference foot height below the
    metadata's ``fcs_contact_height``, and sole speed below ``fcs_contact_speed`` if set: the env's
    rule, ``motion.clip.contact_schedule``); None for the other variants (the clip's labels)."""
    c = meta.get("controller") or {}
    if not c.get("fcs"):
        return None
    from hybridmimic_rl.motion.clip import contact_schedule

    return contact_schedule(clip, float(c.get("fcs_contact_height", 0.007)), c.get("fcs_contact_speed"))


class ClipSampler:
    """Reference at time t (linear interpolation; quaternions nlerp); holds the last frame."""

    def __init__(self, clip, contact: np.ndarray | None = None) -> None:
        """``contact (T, 2)``: the contact labels to sample (default: the clip's own)."""
        self.fps = float(clip.fps)
        self.jp, self.jv = np.asarray(clip.joint_pos, float), np.asarray(clip.joint_vel, float)
        self.bp, self.bq = np.asarray(clip.body_pos_w, float)[:, 0], np.asarray(clip.body_quat_w, float)[:, 0]
        self.bv, self.bw = (
            np.asarray(clip.body_lin_vel_w, float)[:, 0],
            np.asarray(clip.body_ang_vel_w, float)[:, 0],
        )
        self.contact = np.asarray(clip.contact if contact is None else contact, float)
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
    if "base_lin_vel" in ref:  # the opt-in term (not in Table I): the reference's travel, trunk frame
        terms["ref_base_lin_vel_b"] = quat_apply_inverse(qpos[3:7], ref["base_lin_vel"])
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


def decode_action(
    meta: dict,
    a: np.ndarray,
    base_quat: np.ndarray,
    ref_contact: np.ndarray,
    ref_joint_pos: np.ndarray | None = None,
    ref_xdot: np.ndarray | None = None,
) -> dict:
    """Raw action → q_cmd, u_ref, w, xdot_cmd (world), as the env's ``process_actions``;
    ``ref_joint_pos``: the observation step's reference joints, the base of q_cmd when the metadata's
    ``joint_pos_base`` is ``"reference"``; ``ref_xdot (6,)``: that step's reference trunk velocity
    ``[v; omega]`` (world), added to xdot_cmd when the metadata's ``xdot_base`` is ``"reference"``."""
    act = meta["action"]
    a = np.clip(np.asarray(a, dtype=np.float64), -act["clip"], act["clip"])
    out, i = {}, 0
    for name, d in act["layout"]:
        out["raw_" + name] = a[i : i + d]
        i += d
    q0, tau = np.asarray(meta["default_joint_pos"]), np.asarray(meta["torque_limit"])
    base = act.get("joint_pos_base", "default")
    if base == "reference":
        if ref_joint_pos is None:
            raise ValueError("deploy: metadata joint_pos_base is 'reference': pass the reference joints")
        q_base = np.asarray(ref_joint_pos, dtype=np.float64)
    elif base == "default":
        q_base = q0
    else:
        raise ValueError(f"deploy: metadata action.joint_pos_base {base!r}: not 'default' or 'reference'")
    res = {"q_cmd": q_base + np.asarray(act["joint_pos_scale"]) * out["raw_q_cmd"]}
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
    xbase = act.get("xdot_base", "zero")
    if xbase == "reference":
        if ref_xdot is None:
            raise ValueError("deploy: metadata xdot_base is 'reference': pass the reference trunk velocity")
        res["xdot_cmd"] = res["xdot_cmd"] + np.asarray(ref_xdot, dtype=np.float64)
    elif xbase != "zero":
        raise ValueError(f"deploy: metadata action.xdot_base {xbase!r}: not 'zero' or 'reference'")
    return res


def controller_params(meta: dict) -> CentroidalParams:
    """The controller gains of the deploy metadata (``meta["controller"]``, with ``use_rtc``). A
    -RTC export has no ``K_tau`` (its cost has no reference-torque term): the weight is 0."""
    c = dict(meta["controller"])
    if not c.get("use_rtc", True):
        c.setdefault("K_tau", 0.0)
    return CentroidalParams.from_cfg(c)


def initial_state(model: mujoco.MjModel, ref: dict) -> tuple[np.ndarray, np.ndarray]:
    qpos = np.concatenate([ref["base_pos"], ref["base_quat"], ref["joint_pos"]])
    w_body = quat_apply_inverse(ref["base_quat"], ref["base_ang_vel"])  # MuJoCo: free-joint omega, body frame
    qvel = np.concatenate([ref["base_lin_vel"], w_body, ref["joint_vel"]])
    if qpos.shape != (model.nq,) or qvel.shape != (model.nv,):
        raise ValueError(f"deploy: reference state sizes {qpos.shape}/{qvel.shape} differ from the model's")
    return qpos, qvel


def foot_vertical_grf(model: mujoco.MjModel, data: mujoco.MjData, floor_geom: int, foot_bodies) -> np.ndarray:
    """Vertical floor reaction force (N, world z) on each foot body, summed over its floor contacts
    (call after ``mj_step2``: the forces that acted during the step, as the training backend)."""
    out = np.zeros(len(foot_bodies))
    f6 = np.zeros(6)
    for c in range(data.ncon):
        con = data.contact[c]
        g1, g2 = int(con.geom[0]), int(con.geom[1])
        if floor_geom not in (g1, g2) or con.efc_address < 0:
            continue
        other, sign = (g2, 1.0) if g1 == floor_geom else (g1, -1.0)  # the force acts on geom2
        mujoco.mj_contactForce(model, data, c, f6)
        fz = sign * (con.frame.reshape(3, 3).T @ f6[:3])[2]
        body = int(model.geom_bodyid[other])
        for k, fb in enumerate(foot_bodies):
            if body == fb:
                out[k] += fz
    return out
