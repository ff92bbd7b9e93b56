"""Honest flights: make the retargeted CoM ballistic while both feet are off the floor.

A kinematic retarget follows the human pelvis and limbs; the robot's CoM, with the robot's mass
distribution and a leg swinging up (a soccer kick's leap), does not follow the human's parabola
(10_06: -1.1 m/s^2 in a flight where the human's CoM falls at -10.7). The edit:

1. from the first IK pass, the robot CoM ``c (T, 3)``;
2. the smallest correction ``delta (T, 3)`` (least ``sum |delta|^2 + SMOOTH sum |second
   difference of delta|^2``) such that on every flight frame ``k`` (both feet off in the
   schedule) the second difference of ``c + delta`` is ``(0, 0, -g) dt^2``: ballistic from the
   take-off frame to the touch-down frame. In the air this is the least-squares ``-g`` parabola
   through the kinematic CoM; around the flight the correction fades within a few frames of
   stance, where the velocity change becomes part of the push-off and the landing (stance
   accelerations are free: the legs push);
3. the IK targets (pelvis, knees, arms, the soles in the air) move by ``delta``, pinned soles
   stay, and a CoM task (weighted in and out around the flight) tracks ``c + delta``;
4. in the flight frames the remaining CoM error is removed by moving the root (the whole robot
   translates with it; both feet are in the air): onto the ``-g`` path between the CoM the IK
   gave on the stance frames either side of the flight (:func:`flight_path`), so the take-off and
   touch-down frames' accelerations are also those of a flight (the IK's CoM on the stance frame
   beside a flight misses ``c + delta`` by up to 9 mm, jump_cmu's push-off: a flight path through
   ``c + delta`` then starts 3.4 g down on its first frame, a floor that pulls).
"""

from __future__ import annotations

import numpy as np

from robots.t1.constants import GRAVITY

from .quality import kinematics, stance_intervals
from .retarget_targets import TOE_EDGE, pin_weight

FLOOR_MARGIN = 0.003  # m: lowest point of a foot in the air above the floor after the shift
SMOOTH = 30.0  # weight of the second differences: the correction fades over ~SMOOTH^(1/4) = 2.3 frames


def second_difference_matrix(T: int) -> np.ndarray:
    """``(T-2, T)`` rows ``x_{k-1} - 2 x_k + x_{k+1}`` for ``k = 1 .. T-2``."""
    D = np.zeros((T - 2, T))
    i = np.arange(T - 2)
    D[i, i], D[i, i + 1], D[i, i + 2] = 1.0, -2.0, 1.0
    return D


def ballistic_correction(com: np.ndarray, flight: np.ndarray, fps: float) -> np.ndarray:
    """``delta (T, 3)`` of the module docstring (zero if there is no flight frame)."""
    T = com.shape[0]
    rows = [k for k in np.flatnonzero(flight) if 1 <= k <= T - 2]
    delta = np.zeros_like(com)
    if not rows or T < 3:
        return delta
    D = second_difference_matrix(T)
    A = D[np.array(rows) - 1]  # constrained second differences
    H = SMOOTH * D.T @ D + np.eye(T)
    K = np.block([[H, A.T], [A, np.zeros((len(rows), len(rows)))]])
    dt2 = 1.0 / fps**2
    for axis, acc in ((0, 0.0), (1, 0.0), (2, -GRAVITY)):
        r = acc * dt2 - A @ com[:, axis]
        sol = np.linalg.solve(K, np.r_[np.zeros(T), r])
        delta[:, axis] = sol[:T]
    return delta


def shifted_targets(tg: dict[str, np.ndarray], delta: np.ndarray, flight: np.ndarray
                    ) -> dict[str, np.ndarray]:
    """The IK targets moved by ``delta``; a pinned sole stays (in stance, and fading over the pin
    blend outside it), except in the air, where the whole robot moves."""
    out = dict(tg)
    for key in ("pelvis", "l_knee", "r_knee", "l_elbow", "r_elbow", "l_hand", "r_hand"):
        out[key] = tg[key] + delta
    for s in "lr":
        free = np.where(flight, 1.0, 1.0 - tg[f"{s}_pin"])
        sole = tg[f"{s}_sole"] + free[:, None] * delta
        # a foot about to land is not pushed through the floor: its box stays FLOOR_MARGIN above it
        floor = TOE_EDGE * np.abs(np.sin(tg[f"{s}_pitch"])) + FLOOR_MARGIN
        sole[:, 2] = np.where(flight, np.maximum(sole[:, 2], floor), sole[:, 2])
        out[f"{s}_sole"] = sole
    return out


def flight_path(com: np.ndarray, flight: np.ndarray, fps: float) -> np.ndarray:
    """``(T, 3)``: ``com`` with every flight ``[a, b)`` that has a stance frame on both sides
    replaced by the ballistic path (``(0, 0, -g)`` second differences on frames ``a .. b-1``)
    from ``com[a-1]`` to ``com[b]``; a flight at the clip's edge is left as it is."""
    out = np.array(com, dtype=np.float64, copy=True)
    T = out.shape[0]
    for a, b in stance_intervals(flight):
        if a < 1 or b > T - 1:
            continue
        k = np.arange(a - 1, b + 1)
        s = (k - (a - 1)) / (b - a + 1.0)
        path = (1.0 - s)[:, None] * out[a - 1] + s[:, None] * out[b]
        path[:, 2] += 0.5 * GRAVITY * (k - (a - 1)) * (b - k) / fps**2
        out[a:b] = path[1:-1]
    return out


def make_flights_ballistic(qpos: np.ndarray, tg: dict[str, np.ndarray], flight: np.ndarray, fps: float,
                           solve, com: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Steps 1-4 of the module docstring on a first-pass ``qpos``; ``solve(targets, com=,
    com_weight=)`` is the IK (:func:`.retarget_solve.solve`). Returns the new ``qpos`` and the
    CoM correction ``delta``. ``com (T, 3)``: the CoM path to correct instead of ``qpos``'s (the
    stance balance's, :mod:`.retarget_balance`); its CoM task then stays on over the whole clip,
    so the stance frames keep that CoM."""
    hold = com is not None
    com = kinematics(qpos).com if com is None else com
    delta = ballistic_correction(com, flight, fps)
    if not np.any(delta):
        return qpos, delta
    weight = np.ones(qpos.shape[0]) if hold else pin_weight(flight)
    q = solve(shifted_targets(tg, delta, flight), com=com + delta, com_weight=weight)
    kin = kinematics(q)
    residual = flight_path(np.where(flight[:, None], com + delta, kin.com), flight, fps) - kin.com
    # the root moves the whole robot; keep the feet in the air above the floor
    residual[:, 2] = np.maximum(residual[:, 2], FLOOR_MARGIN - kin.foot_low().min(axis=1))
    q = q.copy()
    q[flight, :3] += residual[flight]
    return q, delta
