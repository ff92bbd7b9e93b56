"""Footstep plans and swing-foot curves.

A foot plan is the initial ground pose of each foot plus a list of :class:`Swing` intervals.
Between swings a foot is in stance (fixed pose, on the floor). During a swing of normalised
time ``tau in [0, 1]`` the foot moves with

* horizontal position ``lerp(start, end, s(tau)) + excursion * b(tau)``,
* height ``height * b(tau)`` (+ an optional extra height profile, used by the jump),
* yaw ``lerp(yaw0, yaw1, s(tau))`` and pitch ``pitch * b(tau)``,

with the minimum-jerk ramp ``s = 10 tau^3 - 15 tau^4 + 6 tau^5`` and the bump
``b = 64 tau^3 (1 - tau)^3`` (peak 1 at ``tau = 1/2``). Both have zero first and second
derivative at ``tau = 0, 1``: the foot lifts off and touches down with zero velocity and
acceleration.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

LEFT, RIGHT = 0, 1


@dataclass(frozen=True)
class FootPose:
    """Ground pose of a foot's sole site: position on the floor and heading."""

    x: float
    y: float
    yaw: float = 0.0

    @property
    def xy(self) -> np.ndarray:
        return np.array([self.x, self.y])


@dataclass(frozen=True)
class Swing:
    """One swing of ``foot`` (LEFT/RIGHT) over ``[t0, t1]`` from its current pose to ``end``."""

    foot: int
    t0: float
    t1: float
    end: FootPose
    height: float = 0.06
    excursion: tuple[float, float] = (0.0, 0.0)  # extra xy bump at mid-swing (a kick)
    pitch: float = 0.0  # foot pitch at mid-swing (rad, + = toe down)


def min_jerk(tau: np.ndarray) -> np.ndarray:
    """Minimum-jerk ramp 0 -> 1 on ``tau`` clipped to [0, 1]."""
    tau = np.clip(tau, 0.0, 1.0)
    return tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)


def bump(tau: np.ndarray) -> np.ndarray:
    """``64 tau^3 (1 - tau)^3``: 0 at both ends (with 2 zero derivatives), 1 at the middle."""
    tau = np.clip(tau, 0.0, 1.0)
    return 64.0 * tau**3 * (1.0 - tau) ** 3


def smooth_step(t: np.ndarray, t0: float, t1: float, v0, v1):
    """Minimum-jerk transition from ``v0`` (t <= t0) to ``v1`` (t >= t1); broadcasts on values."""
    s = min_jerk((np.asarray(t) - t0) / max(t1 - t0, 1e-9))
    v0, v1 = np.asarray(v0, dtype=np.float64), np.asarray(v1, dtype=np.float64)
    return v0 + (v1 - v0) * s.reshape(s.shape + (1,) * v0.ndim)


@dataclass(frozen=True)
class FootTracks:
    """Sampled foot trajectories: ``pos (T,2,3)`` sole-site positions, ``yaw/pitch (T,2)``,
    ``contact (T,2)`` bool (planned stance)."""

    pos: np.ndarray
    yaw: np.ndarray
    pitch: np.ndarray
    contact: np.ndarray


def validate_swings(initial: tuple[FootPose, FootPose], swings: list[Swing]) -> None:
    """Swings of the same foot must be ordered and non-overlapping, with t1 > t0."""
    for foot in (LEFT, RIGHT):
        last = -np.inf
        for sw in [s for s in swings if s.foot == foot]:
            if not sw.t1 > sw.t0 or sw.t0 < last:
                raise ValueError(f"foot plan: foot {foot} swing [{sw.t0}, {sw.t1}] overlaps/unordered")
            last = sw.t1
    if len(initial) != 2:
        raise ValueError(f"foot plan: need 2 initial foot poses, got {len(initial)}")


def foot_tracks(initial: tuple[FootPose, FootPose], swings: list[Swing], t: np.ndarray) -> FootTracks:
    """Sample the plan at times ``t (T,)``. Sole height 0 in stance."""
    validate_swings(initial, swings)
    T = t.shape[0]
    pos = np.zeros((T, 2, 3))
    yaw = np.zeros((T, 2))
    pitch = np.zeros((T, 2))
    contact = np.ones((T, 2), dtype=bool)
    for foot in (LEFT, RIGHT):
        cur = initial[foot]
        pos[:, foot, :2] = cur.xy
        yaw[:, foot] = cur.yaw
        for sw in sorted((s for s in swings if s.foot == foot), key=lambda s: s.t0):
            tau = (t - sw.t0) / (sw.t1 - sw.t0)
            s, b = min_jerk(tau), bump(tau)
            inside = (t > sw.t0) & (t < sw.t1)
            after = t >= sw.t1
            xy = cur.xy[None] + (sw.end.xy - cur.xy)[None] * s[:, None]
            xy = xy + np.asarray(sw.excursion)[None] * b[:, None]
            pos[inside, foot, :2] = xy[inside]
            pos[inside, foot, 2] = sw.height * b[inside]
            yaw[inside, foot] = (cur.yaw + (sw.end.yaw - cur.yaw) * s)[inside]
            pitch[inside, foot] = sw.pitch * b[inside]
            contact[inside, foot] = False
            pos[after, foot, :2] = sw.end.xy
            pos[after, foot, 2] = 0.0
            yaw[after, foot] = sw.end.yaw
            cur = sw.end
    return FootTracks(pos=pos, yaw=yaw, pitch=pitch, contact=contact)


def left_load(contact: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Share of the ZMP reference on the left foot, ``lambda (T,)`` in [0, 1] (NaN in flight).

    Single support: 1 (left stance) or 0 (right stance). In a double-support interval the share
    moves with a minimum-jerk ramp from the value of the phase before it to the value of the phase
    after it (0.5 when that phase is the start/end of the clip or a flight phase).
    """
    T = contact.shape[0]
    lam = np.full(T, np.nan)
    ss_l = contact[:, 0] & ~contact[:, 1]
    ss_r = contact[:, 1] & ~contact[:, 0]
    lam[ss_l] = 1.0
    lam[ss_r] = 0.0
    ds = contact[:, 0] & contact[:, 1]
    k = 0
    while k < T:
        if not ds[k]:
            k += 1
            continue
        a = k
        while k < T and ds[k]:
            k += 1
        b = k  # ds frames a..b-1
        before = lam[a - 1] if a > 0 and not np.isnan(lam[a - 1]) else 0.5
        after = lam[b] if b < T and not np.isnan(lam[b]) else 0.5
        ta = t[a - 1] if a > 0 else t[a]
        tb = t[b] if b < T else t[b - 1]
        lam[a:b] = before + (after - before) * min_jerk((t[a:b] - ta) / max(tb - ta, 1e-9))
    return lam
