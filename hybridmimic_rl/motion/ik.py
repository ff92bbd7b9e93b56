"""Whole-body inverse kinematics of the T1 with mink (differential IK, QP solved by daqp).

One :class:`WholeBodyIK` holds a mink ``Configuration`` and a fixed set of tasks:

* frame tasks on named sites/bodies (sole sites, hands, trunk, knees, head ...), each with its own
  position / orientation cost; a target is ``(pos (3,), quat_wxyz (4,) | None)``;
* an optional whole-body CoM task (the synthesiser's LIPM/ZMP CoM is tracked through it);
* a posture task towards ``constants.DEFAULT_QPOS`` (regularises the redundant head/arm/waist dofs);
* optionally a second posture task towards the previous frame's solution (a temporal prior that
  keeps redundant dofs such as waist/hip yaw from jumping when a joint limit becomes active);
* ``ConfigurationLimit`` (hinge ranges are hard QP inequalities) and, optionally, a
  ``CollisionAvoidanceLimit`` between robot geoms and the floor plane;
* optionally a :class:`StepLimit`: each hinge may change at most ``max_step`` from the previous
  frame's solution (a joint-speed limit ``|q_dot| <= max_step * fps`` as a hard QP inequality).

``solve_frame`` runs a few Gauss-Newton-like QP iterations from the previous frame's solution
(warm start), so a trajectory is solved frame by frame in order.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mink
import mujoco
import numpy as np

from robots.t1.constants import DEFAULT_QPOS, FLOOR_GEOM, T1_XML


@dataclass(frozen=True)
class FrameSpec:
    """One frame task: MuJoCo object name/type and per-axis costs (0 disables that part)."""

    name: str
    frame_type: str  # "site" | "body"
    position_cost: float
    orientation_cost: float


@dataclass
class IKConfig:
    """Costs and iteration budget of :class:`WholeBodyIK`."""

    frames: dict[str, FrameSpec] = field(default_factory=dict)
    com_cost: tuple[float, float, float] | None = None
    posture_cost: float | np.ndarray = 1e-2  # scalar or (nv,)
    posture_q: np.ndarray = field(default_factory=lambda: DEFAULT_QPOS.copy())
    smooth_cost: float = 0.0  # posture task towards the previous frame's solution (temporal prior)
    damping: float = 1e-4
    iters: int = 8
    tol: float = 1e-5  # stop when the tangent step norm is below this
    floor_geoms: tuple[str, ...] = ()  # geoms kept above the floor by a collision limit
    floor_margin: float = 0.0
    solver: str = "daqp"
    max_step: np.ndarray | None = None  # (nv - 6,) largest hinge change per frame (StepLimit); None: off


class StepLimit(mink.Limit):
    """Hard bound on each hinge's change from a reference configuration (the previous frame):
    ``|q_i + dq_i - q_ref_i| <= max_step_i``, i.e. ``G dq <= h`` with ``G = [P; -P]``. Per frame
    at ``fps`` this bounds the hinge speeds of the finite-difference velocity to ``max_step * fps``
    (central differences included: their mean of two steps is no larger). Inactive until
    :meth:`set_reference` is called (the first frame of a trajectory has no previous frame)."""

    def __init__(self, model: mujoco.MjModel, max_step: np.ndarray):
        self.max_step = np.asarray(max_step, dtype=np.float64)
        if self.max_step.shape != (model.nv - 6,) or np.any(self.max_step <= 0.0):
            raise ValueError(f"StepLimit: max_step must be ({model.nv - 6},) positive, got {self.max_step}")
        self.P = np.eye(model.nv)[6:]
        self.q_ref: np.ndarray | None = None

    def set_reference(self, q: np.ndarray | None) -> None:
        """The configuration the hinge changes are measured from (None: the limit is off)."""
        self.q_ref = None if q is None else np.asarray(q, dtype=np.float64)[7:].copy()

    def compute_qp_inequalities(self, configuration: mink.Configuration, dt: float) -> mink.Constraint:
        del dt  # the bound is on the displacement of one frame, not a velocity of the QP step
        if self.q_ref is None:
            return mink.Constraint()
        q = configuration.q[7:]
        upper = np.maximum(self.q_ref + self.max_step - q, 0.0)
        lower = np.maximum(q - (self.q_ref - self.max_step), 0.0)
        return mink.Constraint(G=np.vstack([self.P, -self.P]), h=np.concatenate([upper, lower]))


def model_t1() -> mujoco.MjModel:
    """A fresh T1 model (mink keeps its own MjData on it)."""
    return mujoco.MjModel.from_xml_path(str(T1_XML))


class WholeBodyIK:
    """Frame-by-frame whole-body IK with warm start; see module docstring."""

    def __init__(self, cfg: IKConfig, model: mujoco.MjModel | None = None, q0: np.ndarray | None = None):
        self.cfg = cfg
        self.model = model_t1() if model is None else model
        q_init = DEFAULT_QPOS.copy() if q0 is None else np.asarray(q0, dtype=np.float64).copy()
        if q_init.shape != (self.model.nq,):
            raise ValueError(f"WholeBodyIK: q0 shape {q_init.shape}, expected ({self.model.nq},)")
        self.configuration = mink.Configuration(self.model, q_init)
        self.frame_tasks: dict[str, mink.FrameTask] = {}
        for key, spec in cfg.frames.items():
            self.frame_tasks[key] = mink.FrameTask(
                spec.name,
                spec.frame_type,
                position_cost=spec.position_cost,
                orientation_cost=spec.orientation_cost,
                lm_damping=1e-3,
            )
        self.com_task = None if cfg.com_cost is None else mink.ComTask(cost=np.asarray(cfg.com_cost))
        self.posture_task = mink.PostureTask(self.model, cost=cfg.posture_cost)
        self.posture_task.set_target(np.asarray(cfg.posture_q, dtype=np.float64))
        self.smooth_task = None
        if cfg.smooth_cost > 0.0:
            self.smooth_task = mink.PostureTask(self.model, cost=cfg.smooth_cost)
        self.limits: list = [mink.ConfigurationLimit(self.model, gain=0.95)]
        if cfg.floor_geoms:
            self.limits.append(
                mink.CollisionAvoidanceLimit(
                    self.model,
                    geom_pairs=[(list(cfg.floor_geoms), [FLOOR_GEOM])],
                    minimum_distance_from_collisions=cfg.floor_margin,
                    collision_detection_distance=0.05,
                    gain=0.85,
                )
            )
        self.step_limit = None if cfg.max_step is None else StepLimit(self.model, cfg.max_step)
        if self.step_limit is not None:
            self.limits.append(self.step_limit)

    @property
    def q(self) -> np.ndarray:
        return self.configuration.q.copy()

    def reset(self, q: np.ndarray) -> None:
        self.configuration.update(np.asarray(q, dtype=np.float64).copy())

    def solve_frame(
        self,
        targets: dict[str, tuple[np.ndarray, np.ndarray | None]],
        com: np.ndarray | None = None,
        iters: int | None = None,
        from_previous: bool = True,
    ) -> np.ndarray:
        """Move the configuration towards ``targets`` (keys of ``cfg.frames``); returns ``qpos``.

        Frames not in ``targets`` keep their previous target (or are inactive if never set). With a
        ``cfg.max_step``, ``from_previous`` bounds the hinge changes from the configuration this call
        starts at (the previous frame); ``False`` lifts the bound (a trajectory's first frame).
        """
        if self.step_limit is not None:
            self.step_limit.set_reference(self.configuration.q if from_previous else None)
        for key, (pos, quat) in targets.items():
            if key not in self.frame_tasks:
                raise KeyError(f"WholeBodyIK: no frame task {key!r}; have {sorted(self.frame_tasks)}")
            pos = np.asarray(pos, dtype=np.float64)
            if not np.all(np.isfinite(pos)) or (quat is not None and not np.all(np.isfinite(quat))):
                raise ValueError(f"WholeBodyIK: non-finite target for {key!r}: {pos}, {quat}")
            rot = mink.SO3.identity() if quat is None else mink.SO3(np.asarray(quat, dtype=np.float64))
            self.frame_tasks[key].set_target(mink.SE3.from_rotation_and_translation(rot, pos))
        tasks: list = [t for t in self.frame_tasks.values() if t.transform_target_to_world is not None]
        if self.com_task is not None:
            if com is None:
                raise ValueError("WholeBodyIK: the config has a CoM task but no com target was given")
            self.com_task.set_target(np.asarray(com, dtype=np.float64))
            tasks.append(self.com_task)
        tasks.append(self.posture_task)
        if self.smooth_task is not None:
            self.smooth_task.set_target(self.configuration.q.copy())  # the previous frame (warm start)
            tasks.append(self.smooth_task)
        for _ in range(self.cfg.iters if iters is None else iters):
            vel = mink.solve_ik(
                self.configuration,
                tasks,
                1.0,
                self.cfg.solver,
                damping=self.cfg.damping,
                limits=self.limits,
            )
            self.configuration.integrate_inplace(vel, 1.0)
            if np.linalg.norm(vel) < self.cfg.tol:
                break
        q = self.configuration.q.copy()
        if not np.all(np.isfinite(q)):
            raise FloatingPointError("WholeBodyIK: IK produced a non-finite configuration")
        return q

    def frame_error(self, key: str) -> np.ndarray:
        """Current 6-vector error of one frame task (position first, then orientation)."""
        return self.frame_tasks[key].compute_error(self.configuration)


def site_pose(model: mujoco.MjModel, data: mujoco.MjData, site: str) -> tuple[np.ndarray, np.ndarray]:
    """World position and wxyz quaternion of a site (after ``mj_kinematics``)."""
    s = data.site(site)
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, s.xmat)
    return s.xpos.copy(), quat
