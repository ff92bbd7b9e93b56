"""Stance balance: put the retargeted CoM's cart-table ZMP over the pinned stance feet.

A kinematic retarget follows the scaled human pelvis while it places the legs from the T1's own,
wider hips and pins the stance feet, so in single support the T1's CoM stays 6-18 cm inside the
stance foot's line (docs/MOTIONS.md, "Gates of the mocap clips"). The balance step does what the
built-in clips do (:mod:`.synth.com`, docs/MOTIONS.md "How a built-in clip is made"):

1. **ZMP reference** from the retargeted feet and the contact schedule
   (:func:`zmp_reference`): per foot the sole target moved ``standing().zmp_offset`` along the
   foot and ``ZMP_INWARD`` towards the other foot (to its toe edge when the heel is up); single
   support: the stance foot's point, rolling ``ROLL`` from behind to ahead of it (a mocap step
   carries the CoM past the foot; a fixed point cannot follow a 0.9 m/s walk); double
   support: the minimum-jerk load transfer of :func:`.synth.swing.left_load`; NaN in flight;
2. **CoM xy by batch ZMP preview** (:func:`.synth.com.zmp_preview_batch`, cart-table model
   ``p = c - z c_ddot / (g + z_ddot)``) at the first pass's CoM height (kept), starting and
   ending at rest over the first / last frame's ZMP reference point;
3. the IK targets move by ``delta = (new CoM - old CoM)`` in xy (pelvis, knees, arms, a swing
   sole fading with the pin blend; pinned soles stay: :func:`.retarget_flight.shifted_targets`),
   and the IK is solved again with a CoM task towards the new CoM (off in flights, which the
   flight edit makes ballistic afterwards); the CoM the legs then give is measured and the shift
   corrected by the remaining error (``ITERS`` passes). With the least-shift target each pass
   moves the targets by ``DAMP`` of the remaining CoM change (undamped, walk_to_squat_cmu's ZMP
   margin went -15, +0.8, -30, -34, -32, -26, -0.7 mm over 7 passes; damped, its best pass gives
   +7.8 mm). The passes still do not converge monotonically, so the step returns **the pass that
   the gates judge best** (:func:`pass_score`: fewest failed gates other than ``zmp``, then the
   largest ZMP margin; the gates of :func:`.quality.clip_gates` with ``dynamic=True`` on the
   pass's ground-aligned clip). With ``push`` each pass's CoM height target is the IK's, lowered
   where it falls faster than ``(1 - FORCE_MIN) g`` (:mod:`.retarget_force`), and the pelvis, knee
   and arm targets move down with it (``DAMP`` of the change per pass, as in xy).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.ndimage import gaussian_filter1d

from robots.t1.constants import GRAVITY, JOINT_NAMES

from .clip import clip_from_trajectory
from .quality import clip_gates, kinematics, schedule_meta, stance_intervals
from .retarget_flight import shifted_targets
from .retarget_force import pushing_height
from .retarget_solve import ground_align
from .retarget_targets import TOE_EDGE, pin_weight
from .retarget_zmp import constrained_com, frame_supports
from .synth.com import PreviewWeights, second_difference, zmp_preview_batch
from .synth.common import ZMP_INWARD, standing
from .synth.swing import left_load

Z_SMOOTH_S = 0.04  # s: Gaussian sigma of the preview model's CoM height
WEIGHTS = PreviewWeights(rest=1e-2)  # weak rest: a trimmed clip starts and ends in motion
HEEL_UP = 0.05  # rad: a foot pitched (heel up) this much stands on its toe edge
TOE_IN = 0.015  # m: the ZMP point of a foot on its toe edge, behind the edge
ROLL = 0.06  # m: the single-support ZMP point rolls from this far behind to this far ahead (heel to toe)
Finish = Callable[[np.ndarray, dict[str, np.ndarray], np.ndarray], np.ndarray]  # (qpos, targets, com)
ITERS = 10  # IK passes of the balance step (each re-solves the CoM target from the CoM the last pass gave)
DAMP = 0.5  # share of the remaining least-shift CoM change a pass adds to the target shift


def single_support_phase(stance: np.ndarray) -> np.ndarray:
    """``(T, 2)`` per foot: in each run of frames where it is the only foot on the floor, the
    phase ``-1 .. 1`` from the run's first to its last frame (0 elsewhere)."""
    out = np.zeros(stance.shape)
    for i in range(2):
        for a, b in stance_intervals(stance[:, i] & ~stance[:, 1 - i]):
            out[a:b, i] = np.linspace(-1.0, 1.0, b - a) if b - a > 1 else 0.0
    return out


def foot_points(tg: dict[str, np.ndarray], offset: float, stance: np.ndarray | None = None) -> np.ndarray:
    """``(T, 2, 2)`` per foot ZMP point of the sole targets (module docstring, step 1); with
    ``stance``, the point rolls from ``ROLL`` behind to ``ROLL`` ahead of it over each single
    support (:func:`single_support_phase`)."""
    phase = np.zeros((tg["l_sole"].shape[0], 2)) if stance is None else single_support_phase(stance)
    pts = []
    for i, s in enumerate("lr"):
        yaw = tg[f"{s}_yaw"]
        fwd = np.stack([np.cos(yaw), np.sin(yaw)], axis=-1)
        left = np.stack([-np.sin(yaw), np.cos(yaw)], axis=-1)
        inward = -left if i == 0 else left
        # a foot with its heel up stands on its toe edge: the point moves there (TOE_IN behind it)
        p = tg[f"{s}_pitch"]
        b = np.clip(p / HEEL_UP, 0.0, 1.0)
        along = (1.0 - b) * (offset + ROLL * phase[:, i]) + b * (TOE_EDGE * np.cos(p) - TOE_IN)
        pts.append(tg[f"{s}_sole"][:, :2] + along[:, None] * fwd + ZMP_INWARD * inward)
    return np.stack(pts, axis=1)


def zmp_reference(tg: dict[str, np.ndarray], stance: np.ndarray, fps: float) -> np.ndarray:
    """``(T, 2)`` ZMP reference of the targets on the schedule ``stance (T, 2)``; NaN in flight."""
    t = np.arange(stance.shape[0]) / fps
    lam = left_load(np.asarray(stance, dtype=bool), t)
    pts = foot_points(tg, standing().zmp_offset, np.asarray(stance, dtype=bool))
    return lam[:, None] * pts[:, 0] + (1.0 - lam[:, None]) * pts[:, 1]


def preview_height(z: np.ndarray, fps: float) -> np.ndarray:
    """The height the preview model uses: the IK CoM height smoothed over ``Z_SMOOTH_S`` (its
    frame-to-frame second differences are noise of several m/s^2), with downward accelerations
    limited to ``-g`` (a flight's; the cart-table model has no force below that; if that does not
    converge, a constant height)."""
    zs = gaussian_filter1d(np.asarray(z, dtype=np.float64), Z_SMOOTH_S * fps, mode="nearest")
    dt = 1.0 / fps
    for _ in range(200):  # limit z_ddot >= -g: lowering frame k by e raises its z_ddot by 2 e / dt^2
        zdd = second_difference(zs[:, None], dt)[:, 0]
        bad = np.flatnonzero(zdd[1:-1] < -GRAVITY + 0.01) + 1
        if bad.size == 0:
            return zs
        zs[bad] -= (-GRAVITY + 0.02 - zdd[bad]) * dt**2 / 2.0
    return np.full_like(zs, np.median(zs))  # no convergence: constant height


def balanced_com(com: np.ndarray, tg: dict[str, np.ndarray], stance: np.ndarray, fps: float) -> np.ndarray:
    """``(T, 3)``: the CoM ``com`` with its xy from ZMP preview on the reference (height kept)."""
    p_ref = zmp_reference(tg, stance, fps)
    ends = [p_ref[k] if np.all(np.isfinite(p_ref[k])) else com[k, :2] for k in (0, -1)]
    out = com.copy()
    z = preview_height(com[:, 2], fps)
    out[:, :2] = zmp_preview_batch(p_ref, z, 1.0 / fps, ends[0], ends[1], WEIGHTS)
    return out


def least_shift_com(com: np.ndarray, kin, stance: np.ndarray, fps: float) -> np.ndarray:
    """``(T, 3)``: the CoM ``com`` with its xy moved as little as the support requires
    (:func:`.retarget_zmp.constrained_com`) at the preview height (:func:`preview_height`)."""
    out = com.copy()
    out[:, :2] = constrained_com(com[:, :2], com[:, 2], frame_supports(kin, stance), fps)
    return out


def pass_score(qpos: np.ndarray, stance: np.ndarray, flight: np.ndarray, fps: float) -> tuple[int, float]:
    """``(failed gates other than zmp, -ZMP margin)`` of a balance pass (smaller is better): the
    gates the library report judges a mocap clip by (:func:`.quality.clip_gates`, ``dynamic=True``)
    on the pass's clip, ground aligned as the retargeter does (the stance feet on ``z = 0``)."""
    q = ground_align(qpos, stance)
    clip = clip_from_trajectory(q[:, :3], q[:, 3:7], q[:, 7:], fps, JOINT_NAMES,
                                {"contact_schedule": schedule_meta(stance, flight, fps)})
    gates = clip_gates(clip, dynamic=True)
    zmp = next(g.value for g in gates if g.name == "zmp")
    return sum(not g.passed for g in gates if g.name != "zmp"), -float(zmp)


def balance_stance(qpos: np.ndarray, tg: dict[str, np.ndarray], stance: np.ndarray, flight: np.ndarray,
                   fps: float, solve, iters: int = ITERS, method: str = "least_shift",
                   finish: Finish | None = None, push: bool = True,
                   ) -> tuple[np.ndarray, dict[str, np.ndarray], np.ndarray]:
    """Steps 1-3 of the module docstring on a first-pass ``qpos``; ``solve(targets, com=,
    com_weight=)`` is the IK (:func:`.retarget_solve.solve`). Returns the new ``qpos``, the
    shifted targets and the CoM target ``(T, 3)`` (least shift: of the best pass, :func:`pass_score`;
    reference: of the last). ``finish(qpos, targets, com_target) -> qpos``: what the retargeter
    does to the pass afterwards (the ballistic flight edit), applied before a pass is judged.
    ``push``: the least-shift CoM target's height is also lowered where the floor would have to
    pull (:func:`.retarget_force.pushing_height`, flights excepted), and the targets follow it.
    Too short a clip (< 8 frames) is returned as is."""
    kin0 = kinematics(qpos)
    com0 = kin0.com
    if qpos.shape[0] < 8 or not np.asarray(stance).any():
        return qpos, tg, com0
    weight = 1.0 - pin_weight(flight)  # the CoM task fades out around the flights
    delta = np.zeros_like(com0)
    no_flight = np.zeros(qpos.shape[0], dtype=bool)
    q, shifted, kin = qpos, tg, kin0
    if method != "least_shift":
        target = balanced_com(com0, tg, stance, fps)
        delta[:, :2] = target[:, :2] - com0[:, :2]
    best: tuple | None = None
    for _ in range(max(1, iters)):
        if method == "least_shift":  # the least change of the CoM the legs gave that the support needs
            target = least_shift_com(kin.com, kin, stance, fps)
            if push:  # the floor only pushes
                target[:, 2] = pushing_height(kin.com[:, 2], fps, free=flight)
            delta += DAMP * (target - kin.com) * weight[:, None]
        shifted = shifted_targets(tg, delta, no_flight)
        q = solve(shifted, com=target, com_weight=weight)
        kin = kinematics(q)
        if method != "least_shift":
            delta[:, :2] += (target[:, :2] - kin.com[:, :2]) * weight[:, None]
        else:
            score = pass_score(q if finish is None else finish(q, shifted, target), stance, flight, fps)
            if best is None or score < best[0]:
                best = (score, q, shifted, target)
    if best is not None:
        return best[1], best[2], best[3]
    return q, shifted, target


def blend_flight_com(target: np.ndarray, com: np.ndarray, flight: np.ndarray) -> np.ndarray:
    """``(T, 3)``: the balance CoM ``target`` on stance frames, fading (over the pin blend) into the
    solution's own CoM ``com`` in the flights (the CoM the flight edit then makes ballistic)."""
    w = pin_weight(flight)[:, None]
    return (1.0 - w) * target + w * com
