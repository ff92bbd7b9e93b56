"""The floor only pushes, as the last retargeting edit: the least change of the finished clip's CoM
height that makes its vertical contact force ``m (g + z_ddot)`` at least ``FORCE_MIN`` of the
weight on every frame off a flight, the flights kept ballistic, and the least CoM xy change that
keeps the ZMP inside the support at that height.

Where it is needed (measured on the library's clips, docs/MOTIONS.md "Gates of the mocap clips"):
the balance and flight edits fix the CoM's xy and its flights, but off a flight its height is the
IK's, and nothing bounds its downward acceleration. A swing leg that folds fast (kick_cmu's kicking
knee, 0.9 rad in 3 frames before the leap) or a pelvis that bobs on a quick step
(walk_to_squat_cmu, 3 cm up and down in 6 frames of single support) lifts the CoM at up to 1.1 m/s
and stops it within one or two frames, and a landing whose leg catches the body later than the
flight parabola ends (kick_cmu's touch-down) drops it faster than ``g``: the floor would have to
pull (-2.3 weight). Those frames were also below the ZMP gate's 25 % of the weight, so their
horizontal acceleration was never judged; once they carry weight it is.

One round of the edit (:func:`push_com_height`):

1. the target height ``z* = z + d``, ``d`` the least ``|d|^2 + SMOOTH |second difference of d|^2``
   with second differences of ``z*`` at least ``-(1 - FORCE_MIN) g dt^2`` on every frame off a
   flight and unchanged (``-g dt^2``, ballistic) on the flight frames (:func:`pushing_correction`,
   a dense QP, daqp);
2. the target xy: the least change of the CoM xy that puts the cart-table ZMP at height ``z*``
   inside the stance feet's support (:func:`.retarget_zmp.constrained_com`, the balance step's);
3. the IK runs again (the joint-speed bound and every task as in the last pass) with the targets
   of the last pass moved by the CoM change (pelvis, knees, arms; a sole only in the air) and a CoM
   task towards the target; in a flight the CoM is put on the ``-g`` path between the CoM the legs
   gave either side by moving the root (:func:`.retarget_flight.flight_path`); ``PASSES`` such
   solves, each aiming the CoM task past the target by the error the legs left (the IK tracks the
   CoM to about a mm, and 0.2 mm of second difference is 0.05 weight at 50 fps).

``ROUNDS`` rounds (the second starts from the CoM the first gave: the xy change moves the height
by a little). Tried and not kept: ZMP rows in the height QP itself (the xy path held): on
kick_cmu's push-off the height must then drop 4.4 cm within 3 frames, the root rotation jumps
(``glitch`` 1.08-1.71) and the IK misses the CoM by up to 12 mm.
"""

from __future__ import annotations

import numpy as np
from qpsolvers import solve_qp

from robots.t1.constants import GRAVITY

from .quality import kinematics
from .retarget_flight import FLOOR_MARGIN, SMOOTH, flight_path, second_difference_matrix, shifted_targets
from .retarget_force import FORCE_MIN  # the least vertical force of a height target, as PUSH's
from .retarget_solve import ground_align
from .retarget_zmp import constrained_com, frame_supports

# SMOOTH: the correction's second-difference weight, the flight edit's (about 2 frames)
PASSES = 4  # IK solves per round (each corrects the CoM command by the error of the last)
ROUNDS = 2  # rounds of the edit


def least_second_difference(flight: np.ndarray, fps: float, force_min: float = FORCE_MIN) -> np.ndarray:
    """``(T-2,)`` the least second difference ``z_{k-1} - 2 z_k + z_{k+1}`` the target allows on
    frames ``k = 1 .. T-2``: ``-(1 - force_min) g dt^2`` (a vertical force of at least
    ``force_min`` weights); NaN on flight frames (kept as they are)."""
    flight = np.asarray(flight, dtype=bool)
    out = np.full(flight.shape[0], -(1.0 - force_min) * GRAVITY / fps**2)
    out[flight] = np.nan
    return out[1:-1]


def pushing_correction(z: np.ndarray, flight: np.ndarray, fps: float, force_min: float = FORCE_MIN,
                       smooth: float = SMOOTH) -> np.ndarray:
    """``d (T,)``: the least ``|d|^2 + smooth |D d|^2`` (``D`` the second-difference matrix) with
    ``D (z + d) >= least_second_difference`` off a flight and ``D d = 0`` on the flight frames;
    exactly zero where ``z`` already satisfies every row."""
    z = np.asarray(z, dtype=np.float64)
    T = z.shape[0]
    if T < 3:
        return np.zeros(T)
    lo = least_second_difference(flight, fps, force_min)
    D = second_difference_matrix(T)
    Dz = D @ z
    free = ~np.isnan(lo)
    if np.all(Dz[free] >= lo[free]):
        return np.zeros(T)
    P = np.eye(T) + smooth * D.T @ D
    A = D[~free] if (~free).any() else None
    b = np.zeros(int((~free).sum())) if A is not None else None
    d = solve_qp(P, np.zeros(T), -D[free], Dz[free] - lo[free], A, b, solver="daqp")  # -D d <= D z - lo
    if d is None:
        raise RuntimeError("pushing_correction: the height QP has no solution")
    return np.asarray(d, dtype=np.float64)


def push_round(qpos: np.ndarray, tg: dict[str, np.ndarray], stance: np.ndarray, flight: np.ndarray,
               fps: float, solve, force_min: float = FORCE_MIN, passes: int = PASSES
               ) -> tuple[np.ndarray, dict[str, np.ndarray], np.ndarray]:
    """One round (steps 1-3 of the module docstring): the new ``qpos``, its targets and the
    height change ``d (T,)`` (``qpos`` and ``tg`` themselves if no frame needs one)."""
    com = kinematics(qpos).com
    d = pushing_correction(com[:, 2], flight, fps, force_min)
    if not np.any(d):
        return qpos, tg, d
    target = com.copy()
    target[:, 2] += d
    supports = frame_supports(kinematics(ground_align(qpos, stance)), stance)
    target[:, :2] = constrained_com(com[:, :2], target[:, 2], supports, fps)
    moved = shifted_targets(tg, target - com, flight)
    for side in "lr":  # a sole moves only in the air (a lowered swing sole would meet the floor)
        moved[f"{side}_sole"] = np.where(flight[:, None], moved[f"{side}_sole"], tg[f"{side}_sole"])
    command, weight, q = target.copy(), np.ones(qpos.shape[0]), qpos
    for _ in range(max(1, passes)):
        q = solve(moved, com=command, com_weight=weight).copy()
        kin = kinematics(q)
        residual = flight_path(np.where(flight[:, None], target, kin.com), flight, fps) - kin.com
        residual[:, 2] = np.maximum(residual[:, 2], FLOOR_MARGIN - kin.foot_low().min(axis=1))
        q[flight, :3] += residual[flight]  # in the air the root carries the whole robot
        err = target - kinematics(q).com
        err[flight] = 0.0
        command = command + err
    return q, moved, d


def push_com_height(qpos: np.ndarray, tg: dict[str, np.ndarray], stance: np.ndarray, flight: np.ndarray,
                    fps: float, solve, rounds: int = ROUNDS) -> tuple[np.ndarray, np.ndarray]:
    """``rounds`` rounds of :func:`push_round` on the finished ``qpos`` (``tg``: the targets of the
    IK pass that gave it; ``solve(targets, com=, com_weight=)``: the IK). Returns the new ``qpos``
    and the largest height change of each frame over the rounds, signed, ``(T,)``."""
    flight = np.asarray(flight, dtype=bool)
    total = np.zeros(qpos.shape[0])
    for _ in range(max(1, rounds)):
        qpos, tg, d = push_round(qpos, tg, stance, flight, fps, solve)
        if not np.any(d):
            break
        total += d
    return qpos, total
