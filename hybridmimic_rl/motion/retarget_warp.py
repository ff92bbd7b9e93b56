"""Local slow-down (time warping) of a retarget where the T1 cannot follow the human's timing.

A retarget follows the human's timing (or its Froude-scaled clock, :mod:`.retarget_timing`). Where
the scaled human moves faster than the T1 can, no pose edit at that timing is plausible: a CoM
that falls faster than ``g`` while a foot is on the floor (the floor would have to pull; the
``vertical_force`` gate) or a hinge at its speed limit, where the IK lags its targets. Changing the
clock changes both: slowing the motion by a factor ``f`` divides every velocity by ``f`` and every
acceleration by ``f^2``, so a CoM acceleration ``a < -(1 - FORCE_MIN) g`` needs locally
``f >= sqrt(-a / ((1 - FORCE_MIN) g))`` and a hinge at ``r`` times its limit ``f >= r / SPEED_MAX``
(:func:`slowdown_need`). This is time scaling of a path, as in time-optimal path
parameterisation: the poses and the footholds are the human's, only their timing changes.

Method (:func:`retarget_slowed`):

1. retarget on the current clock (:func:`.retarget.retarget_bvh` with ``clock``; first the
   uniform clock of ``time_scale``);
2. per frame of that clip the slow-down it needs (:func:`slowdown_need`), and a smooth factor
   ``f(t) >= need`` (:func:`slowdown_factor`: the upper envelope of raised-cosine bumps of
   half-width ``WIDTH`` around every frame that needs one, so the rate changes gradually and the
   rate's own change adds little acceleration: ``x'' = x_tt / f^2 - x_t f' / f^3``);
3. the new clock: robot time ``R'(t) = integral of f over the old robot time`` at every old frame
   (:func:`warped_clock`), so the factors of the rounds multiply;
4. retarget again on the new clock (the whole pipeline: contact schedule, pinned feet, balance,
   ballistic flights), and repeat from 2 while a frame still needs a slow-down, up to ``ROUNDS``.

The gates then judge the last retarget like any other; nothing is edited after it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from robots.t1.constants import GRAVITY, VELOCITY_LIMIT

from .clip import MotionClip
from .quality import clip_qpos, kinematics
from .retarget import retarget_bvh
from .retarget_force import FORCE_MIN
from .retarget_timing import Clock

SPEED_MAX = 0.95  # share of VELOCITY_LIMIT a hinge may reach without a slow-down (the IK bound: 0.98)
WIDTH = 0.2  # s: half-width of the raised-cosine bump of the slow-down around a frame that needs it
ROUNDS = 3  # retargets on a new clock at most
MARGIN = 1.05  # a need found again in a later round is raised by this much on top of the factor so far


def slowdown_need(qpos: np.ndarray, fps: float, force_min: float = FORCE_MIN,
                  speed_max: float = SPEED_MAX) -> np.ndarray:
    """``(T,)`` the least slow-down factor (>= 1) each frame of ``qpos`` needs (module docstring):
    ``sqrt(-a / ((1 - force_min) g))`` for a CoM vertical acceleration ``a`` (central second
    difference of the FK CoM height) below ``-(1 - force_min) g``, and ``r / speed_max`` for the
    fastest hinge at ``r`` times its ``VELOCITY_LIMIT`` (central differences), the larger of the two."""
    z = kinematics(qpos).com[:, 2]
    a = np.zeros(z.shape[0])
    a[1:-1] = (z[2:] - 2.0 * z[1:-1] + z[:-2]) * fps**2
    need = np.sqrt(np.maximum(1.0, -a / ((1.0 - force_min) * GRAVITY)))
    ratio = (np.abs(np.gradient(qpos[:, 7:], 1.0 / fps, axis=0)) / VELOCITY_LIMIT).max(axis=1)
    return np.maximum(need, ratio / speed_max)


def slowdown_factor(need: np.ndarray, fps: float, width: float = WIDTH) -> np.ndarray:
    """``(T,)`` smooth factor ``f >= need`` (exactly 1 far from any frame that needs more): the
    upper envelope of ``1 + (need_k - 1) (1 + cos(pi d / width)) / 2`` over the frames ``k`` with
    ``need_k > 1``, ``d = |t - t_k|`` (0 beyond ``width``)."""
    need = np.asarray(need, dtype=np.float64)
    t = np.arange(need.shape[0]) / fps
    f = np.ones_like(t)
    for k in np.flatnonzero(need > 1.0):
        d = np.abs(t - k / fps)
        bump = np.where(d < width, 0.5 * (1.0 + np.cos(np.pi * d / width)), 0.0)
        f = np.maximum(f, 1.0 + (need[k] - 1.0) * bump)
    return f


def warped_clock(clock: Clock, factor: np.ndarray, fps: float) -> Clock:
    """The clock whose robot time is ``clock``'s slowed by ``factor (T,)`` (one value per frame
    ``k / fps`` of a clip made on ``clock``): knots at those frames, the new robot time the
    trapezoid integral of ``factor`` over the old robot time, and the old clock's last knot."""
    f = np.asarray(factor, dtype=np.float64)
    t_old = np.arange(f.shape[0]) / fps
    t_new = np.r_[0.0, np.cumsum(0.5 * (f[1:] + f[:-1])) / fps]
    end_old = float(clock.robot[-1])
    if end_old > t_old[-1] + 1e-12:  # the time after the clip's last frame, at its last factor
        t_old, t_new = np.r_[t_old, end_old], np.r_[t_new, t_new[-1] + f[-1] * (end_old - t_old[-1])]
    return Clock(clock.human_time(t_old), t_new)


def retarget_slowed(source: str | Path, start: float | None = None, end: float | None = None,
                    rounds: int = ROUNDS, width: float = WIDTH, **kw) -> tuple[MotionClip, np.ndarray]:
    """:func:`.retarget.retarget_bvh` (``start``, ``end`` and ``kw`` passed on) slowed down locally
    where the T1 cannot follow (module docstring); the last retarget's clip and schedule. Its
    ``meta["time_warp"]`` holds the clock (rate range and knots) and the rounds' largest needs."""
    fps = float(kw.get("fps", 50.0))
    clip, stance = retarget_bvh(source, start=start, end=end, **kw)
    t0, t1 = clip.meta["trim_s"]
    factor0 = float(clip.meta["time_factor"])
    clock = Clock(np.array([0.0, t1 - t0]), np.array([0.0, (t1 - t0) * factor0]))
    needs = [float(slowdown_need(clip_qpos(clip), fps).max())]
    for r in range(max(0, rounds)):
        if needs[-1] <= 1.0:
            break
        need = slowdown_need(clip_qpos(clip), fps)
        if r > 0:  # still short after a slow-down: ask a little more than the need
            need = np.where(need > 1.0, need * MARGIN, need)
        clock = warped_clock(clock, slowdown_factor(need, fps, width), fps)
        clip, stance = retarget_bvh(source, start=start, end=end, clock=clock, **kw)
        needs.append(float(slowdown_need(clip_qpos(clip), fps).max()))
    clip.meta.setdefault("time_warp", {}).update({"round_needs": needs, "width_s": width})
    return clip, stance
