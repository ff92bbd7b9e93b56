"""Whole-body IK of the retargeter's targets (mink, :mod:`.ik`) and the ground alignment.

Frame tasks: pelvis pose, trunk orientation, soles (position + heading/pitch), knees, elbows,
hands; a posture task and a temporal prior; hinge limits as hard constraints and the foot boxes
kept above the floor. A **stance** sole gets ``STANCE_COST``, ten times the swing cost (ramped
with the pin blend ``tg["l_pin"]``), so a planted foot stays where it was pinned and the pelvis
gives way instead. With CoM targets (the ballistic flight edit) a CoM task is weighted in and
out over the flight frames.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from hybridmimic_rl.math.quat_np import matrix_to_quat
from robots.t1.constants import DEFAULT_QPOS, VELOCITY_LIMIT

from .glitch import ROOT_POSITION, ROOT_ROTATION, excess_steps, rotation_steps
from .ik import FrameSpec, IKConfig, WholeBodyIK
from .quality import kinematics
from .synth.plan import posture_costs, yaw_pitch_quat

IK_FRAMES = {
    "pelvis": FrameSpec("Waist", "body", 50.0, 10.0),
    "trunk": FrameSpec("Trunk", "body", 0.0, 5.0),
    "lf": FrameSpec("left_sole", "site", 200.0, 5.0),
    "rf": FrameSpec("right_sole", "site", 200.0, 5.0),
    "lk": FrameSpec("Shank_Left", "body", 10.0, 0.0),
    "rk": FrameSpec("Shank_Right", "body", 10.0, 0.0),
    "le": FrameSpec("left_hand_link", "body", 3.0, 0.0),
    "re": FrameSpec("right_hand_link", "body", 3.0, 0.0),
    "lh": FrameSpec("left_hand", "site", 3.0, 0.0),
    "rh": FrameSpec("right_hand", "site", 3.0, 0.0),
}
STANCE_COST = (2000.0, 300.0)  # sole position / orientation cost while the foot is in stance
COM_COST = 300.0  # CoM task (the ballistic flight edit, :mod:`.retarget_flight`)
FIRST_ITERS = 200  # iterations on the first frame (cold start)
SPIKE_SHARE = 0.5  # a single-frame jump of more than this share of a glitch limit is reported
SMOOTH_COST = 1.0  # temporal prior: posture task towards the previous frame
SPEED_SHARE = 0.98  # share of the T1 joint speed limits the IK may use (hard bound per frame)


def speed_step(fps: float, share: float = SPEED_SHARE) -> np.ndarray:
    """``(23,)`` largest hinge change per frame at ``fps``: ``share * VELOCITY_LIMIT / fps``."""
    return share * VELOCITY_LIMIT / float(fps)


def solve(tg: dict[str, np.ndarray], iters: int = 8, com: np.ndarray | None = None,
          com_weight: np.ndarray | None = None, max_step: np.ndarray | None = None) -> np.ndarray:
    """Frame-by-frame IK of the targets; returns ``qpos (T, nq)``. ``com (T, 3)``: CoM targets,
    tracked with ``COM_COST`` times ``com_weight (T,)`` (0-1). ``max_step (23,)``: the largest
    change of each hinge from one frame to the next (:func:`speed_step`; None: unbounded)."""
    cfg = IKConfig(frames=IK_FRAMES, posture_cost=posture_costs(), smooth_cost=SMOOTH_COST,
                   floor_geoms=("left_foot", "right_foot"), iters=iters,
                   com_cost=None if com is None else (COM_COST,) * 3, max_step=max_step)
    ik = WholeBodyIK(cfg, q0=ik_start(tg))
    T = tg["pelvis"].shape[0]
    qp, qt = matrix_to_quat(tg["pelvis_R"]), matrix_to_quat(tg["trunk_R"])
    feet = {k: yaw_pitch_quat(tg[f"{s}_yaw"], tg[f"{s}_pitch"]) for k, s in (("lf", "l"), ("rf", "r"))}
    swing = (IK_FRAMES["lf"].position_cost, IK_FRAMES["lf"].orientation_cost)

    def solve_at(k: int, n: int) -> np.ndarray:
        for key, pin in (("lf", tg["l_pin"][k]), ("rf", tg["r_pin"][k])):  # ramps with the pin blend
            ik.frame_tasks[key].set_position_cost(swing[0] + pin * (STANCE_COST[0] - swing[0]))
            ik.frame_tasks[key].set_orientation_cost(swing[1] + pin * (STANCE_COST[1] - swing[1]))
        targets = {
            "pelvis": (tg["pelvis"][k], qp[k]), "trunk": (np.zeros(3), qt[k]),
            "lf": (tg["l_sole"][k], feet["lf"][k]), "rf": (tg["r_sole"][k], feet["rf"][k]),
            "lk": (tg["l_knee"][k], None), "rk": (tg["r_knee"][k], None),
            "le": (tg["l_elbow"][k], None), "re": (tg["r_elbow"][k], None),
            "lh": (tg["l_hand"][k], None), "rh": (tg["r_hand"][k], None),
        }
        c = None if com is None else com[k]
        if com is not None:
            ik.com_task.set_cost(np.full(3, COM_COST * float(com_weight[k])))
        return ik.solve_frame(targets, com=c, iters=n, from_previous=k > 0)

    out = np.empty((T, ik.model.nq))
    for k in range(T):
        if k == 0:  # converge the first frame, then again with the temporal prior at that solution
            solve_at(0, FIRST_ITERS)
        out[k] = solve_at(k, FIRST_ITERS if k == 0 else iters)
    return out


def spike_frames(qpos: np.ndarray, fps: float) -> list[int]:
    """Single frames where the solution's root position or rotation jumps out and back (more than
    ``SPIKE_SHARE`` of the glitch limit of :mod:`.glitch` into the frame and out of it, not on
    the frames next to it, not at the clip's ends); reported in the clip's meta. (Solving such a
    frame again from its neighbours' mean gives the same solution on the library's clips: it is
    the optimum of that frame's targets, e.g. a lift-off the foot target makes abruptly.)"""
    R = Rotation.from_quat(qpos[:, [4, 5, 6, 3]]).as_matrix()
    jump = (excess_steps(np.diff(qpos[:, :3], axis=0)) > SPIKE_SHARE * ROOT_POSITION.at(fps)) | (
        excess_steps(rotation_steps(R)) > SPIKE_SHARE * ROOT_ROTATION.at(fps))
    return [k for k in range(2, qpos.shape[0] - 2)
            if jump[k - 1] and jump[k] and not jump[k - 2] and not jump[k + 1]]


def ik_start(tg: dict[str, np.ndarray]) -> np.ndarray:
    """Initial configuration: the home pose under the first pelvis target."""
    q0 = DEFAULT_QPOS.copy()
    q0[:3] = tg["pelvis"][0] + np.array([-0.0625, 0.0, 0.1155])
    return q0


def ground_align(qpos: np.ndarray, stance: np.ndarray) -> np.ndarray:
    """Shift the clip vertically so the stance feet stand on ``z = 0`` (median lowest point of
    the foot box over the stance frames; the lowest foot point of the clip without stances)."""
    low = kinematics(qpos).foot_low()
    ref = float(np.median(low[stance])) if stance.any() else float(low.min())
    out = qpos.copy()
    out[:, 2] -= ref
    return out

