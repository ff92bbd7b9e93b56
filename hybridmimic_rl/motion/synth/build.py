"""Synthesis of the built-in reference clips (footstep plans, batch ZMP preview CoM, ballistic
flight, swing curves, whole-body IK). ``synthesize(name)`` returns the joint-space trajectory."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from hybridmimic_rl.motion.synth.arm_wave import arm_wave
from hybridmimic_rl.motion.synth.clips import backstep, jump, kick, sidestep, walk
from hybridmimic_rl.motion.synth.clips_dynamic import run_circle, walk_to_kneel
from hybridmimic_rl.motion.synth.plan import SynthPlan, solve_plan

BUILDERS: dict[str, Callable[[], SynthPlan]] = {
    "walk": walk,
    "sidestep": sidestep,
    "backstep": backstep,
    "kick": kick,
    "walk_to_kneel": walk_to_kneel,
    "run_circle": run_circle,
    "jump": jump,
}
# clips given directly in joint space: () -> (root_pos, root_quat_wxyz, joint_pos, fps); no plan, no IK
JointSpaceClip = Callable[[], tuple[np.ndarray, np.ndarray, np.ndarray, float]]
JOINT_SPACE: dict[str, JointSpaceClip] = {"arm_wave": arm_wave}
# clips whose IK keeps the leg geoms above the floor with a collision limit (kneeling)
FLOOR_LIMITED = ("walk_to_kneel",)


@dataclass(frozen=True)
class Trajectory:
    """Joint-space result of a synthesised clip (``qpos`` split as ``clip_from_trajectory`` takes it)."""

    name: str
    fps: float
    root_pos: np.ndarray  # (T, 3)
    root_quat: np.ndarray  # (T, 4) wxyz
    joint_pos: np.ndarray  # (T, 23)
    plan: SynthPlan
    max_foot_err: float
    max_com_err: float

    @property
    def qpos(self) -> np.ndarray:
        return np.concatenate([self.root_pos, self.root_quat, self.joint_pos], axis=1)


def synthesize(name: str) -> Trajectory:
    """Plan and solve one built-in clip (deterministic)."""
    if name not in BUILDERS:
        raise KeyError(f"synthesize: unknown clip {name!r}; known: {', '.join(BUILDERS)}")
    plan = BUILDERS[name]()
    res = solve_plan(plan, floor=name in FLOOR_LIMITED)
    q = res.qpos
    return Trajectory(name, plan.fps, q[:, :3].copy(), q[:, 3:7].copy(), q[:, 7:].copy(), plan,
                      float(res.foot_err.max()), float(res.com_err.max()))
