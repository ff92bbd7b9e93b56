"""A synthesised motion plan (task-space targets per frame) and its whole-body IK solve."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hybridmimic_rl.motion.ik import FrameSpec, IKConfig, WholeBodyIK
from hybridmimic_rl.motion.synth.swing import FootTracks
from robots.t1.constants import DEFAULT_QPOS, JOINT_GROUP, NUM_DOF

# Fixed costs of the synthesiser's IK (feet dominate, then CoM, trunk orientation, posture).
FOOT_POS_COST, FOOT_ORI_COST = 300.0, 60.0
COM_COST = 150.0
TRUNK_ORI_COST = 8.0
# posture cost per hinge group: arms, head and waist held near their targets (they must not be
# used to move the CoM), legs nearly free
POSTURE_COST_UPPER, POSTURE_COST_LEGS = 0.5, 1e-2
PELVIS_ORI_COST = 1.0  # pelvis (Waist body) heading: removes the waist-yaw / hip-yaw null space
SMOOTH_COST = 0.3  # temporal prior towards the previous frame's joint angles
EXTRA_COST = 40.0
FLOOR_GEOMS = ("left_shank", "right_shank", "left_thigh", "right_thigh")


def yaw_pitch_quat(yaw: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """wxyz quaternion of ``Rz(yaw) @ Ry(pitch)``; broadcasts, returns ``(..., 4)``."""
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    cp, sp_ = np.cos(pitch / 2), np.sin(pitch / 2)
    return np.stack([cy * cp, -sy * sp_, cy * sp_, sy * cp], axis=-1)


@dataclass
class SynthPlan:
    """Per-frame targets: feet (sole sites), CoM, trunk yaw/pitch, optional extra position targets
    (``{site_or_body: (frame_type, (T,3))}``) and per-frame posture targets ``(T, nq)``."""

    name: str
    fps: float
    t: np.ndarray
    feet: FootTracks
    com: np.ndarray  # (T, 3)
    trunk_yaw: np.ndarray  # (T,)
    trunk_pitch: np.ndarray  # (T,)
    extra: dict[str, tuple[str, np.ndarray]] = field(default_factory=dict)
    extra_active: dict[str, np.ndarray] = field(default_factory=dict)  # (T,) bool per extra
    posture: np.ndarray | None = None
    foot_ori_active: np.ndarray | None = None  # (T, 2) bool; False = position-only foot target
    meta: dict = field(default_factory=dict)

    @property
    def T(self) -> int:
        return self.t.shape[0]


@dataclass(frozen=True)
class IKResult:
    qpos: np.ndarray  # (T, nq)
    foot_err: np.ndarray  # (T, 2) position error norm of the sole targets (m)
    com_err: np.ndarray  # (T,) CoM error norm (m)


def posture_costs() -> np.ndarray:
    """Per-dof posture cost ``(nv,)`` (free-joint entries are ignored by mink)."""
    cost = np.full(NUM_DOF, POSTURE_COST_LEGS)
    for i, group in enumerate(JOINT_GROUP):
        if group in ("arm", "head", "waist"):
            cost[6 + i] = POSTURE_COST_UPPER
    return cost


def make_ik(plan: SynthPlan, floor: bool = False) -> WholeBodyIK:
    frames = {
        "lf": FrameSpec("left_sole", "site", FOOT_POS_COST, FOOT_ORI_COST),
        "rf": FrameSpec("right_sole", "site", FOOT_POS_COST, FOOT_ORI_COST),
        "trunk": FrameSpec("Trunk", "body", 0.0, TRUNK_ORI_COST),
        "pelvis": FrameSpec("Waist", "body", 0.0, PELVIS_ORI_COST),
    }
    for name, (ftype, _) in plan.extra.items():
        frames[name] = FrameSpec(name, ftype, EXTRA_COST, 0.0)
    cfg = IKConfig(frames=frames, com_cost=(COM_COST,) * 3, floor_geoms=FLOOR_GEOMS if floor else (),
                   posture_cost=posture_costs(), smooth_cost=SMOOTH_COST)
    return WholeBodyIK(cfg, q0=DEFAULT_QPOS)


def solve_plan(plan: SynthPlan, iters: int = 6, first_iters: int = 60, floor: bool = False) -> IKResult:
    """Frame-by-frame IK of the plan, warm-started from the previous frame."""
    ik = make_ik(plan, floor=floor)
    T = plan.T
    qpos = np.empty((T, ik.model.nq))
    foot_err = np.empty((T, 2))
    com_err = np.empty(T)
    foot_quat = yaw_pitch_quat(plan.feet.yaw, plan.feet.pitch)
    trunk_quat = yaw_pitch_quat(plan.trunk_yaw, plan.trunk_pitch)
    pelvis_quat = yaw_pitch_quat(plan.trunk_yaw, np.zeros_like(plan.trunk_pitch))
    for k in range(T):
        targets = {
            "lf": (plan.feet.pos[k, 0], foot_quat[k, 0]),
            "rf": (plan.feet.pos[k, 1], foot_quat[k, 1]),
            "trunk": (np.zeros(3), trunk_quat[k]),
            "pelvis": (np.zeros(3), pelvis_quat[k]),
        }
        if plan.foot_ori_active is not None:
            for i, key in enumerate(("lf", "rf")):
                ik.frame_tasks[key].set_orientation_cost(FOOT_ORI_COST if plan.foot_ori_active[k, i] else 0.0)
        for name, (_, arr) in plan.extra.items():
            active = plan.extra_active.get(name, np.ones(T, dtype=bool))[k]
            ik.frame_tasks[name].set_position_cost(EXTRA_COST if active else 0.0)
            targets[name] = (arr[k], None)
        if plan.posture is not None:
            ik.posture_task.set_target(plan.posture[k])
        qpos[k] = ik.solve_frame(targets, com=plan.com[k], iters=first_iters if k == 0 else iters)
        data = ik.configuration.data
        foot_err[k, 0] = np.linalg.norm(data.site("left_sole").xpos - plan.feet.pos[k, 0])
        foot_err[k, 1] = np.linalg.norm(data.site("right_sole").xpos - plan.feet.pos[k, 1])
        com_err[k] = np.linalg.norm(data.subtree_com[1] - plan.com[k])
    return IKResult(qpos=qpos, foot_err=foot_err, com_err=com_err)
