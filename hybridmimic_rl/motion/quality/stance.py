"""Stance gates: a stance foot neither slides (skate) nor hovers, and the clip's contact labels
keep to the contact schedule it was made with.

The **stance frames** are the clip's own contact schedule where it has one: a retargeted clip
stores the schedule found from the human feet in ``meta["contact_schedule"]`` (stance runs per
foot and the flights, in frames at ``fps``; :func:`schedule_masks`). Other clips use their contact
labels (foot low and slow).

* ``foot_skate``: on every pair of consecutive stance frames of a foot, the horizontal speed of the
  foot's touching sole corners (below ``SLIP_TOUCH``; the lowest corner if none touches) is below
  ``SKATE_MAX``. For a flat foot this is the sole's speed; for a foot rolling on its toe edge only
  the toe corners count.
* ``foot_hover``: on every stance frame the lowest point of the foot box is at most ``HOVER_MAX``
  above the floor (penetration is the ``floor_penetration`` gate's).
* ``contact_schedule`` (clips with a schedule): no frame has both feet labelled off outside the
  schedule's flights (the frame before / after a flight, and a one-frame handover between the
  feet without double support, excepted: :func:`gate_schedule`). A walk has no flight and always
  a foot down, so no such frame at all.
"""

from __future__ import annotations

import numpy as np

from .kin import BOTTOM, SLIP_TOUCH, GateResult, Kinematics, runs_to_mask, stance_intervals

SKATE_MAX = 0.03  # m/s
HOVER_MAX = 0.005  # m


def schedule_masks(meta: dict, T: int, fps: float) -> tuple[np.ndarray, np.ndarray] | None:
    """``(stance (T,2) bool, flight (T,) bool)`` from ``meta["contact_schedule"]`` (runs at the
    schedule's own ``fps``, mapped to this clip's frames by time), or None if there is none."""
    sched = meta.get("contact_schedule")
    if not sched:
        return None
    try:
        sfps, runs, fl = float(sched["fps"]), sched["stance"], sched["flights"]
        n = int(sched["frames"])
        stance = np.stack([runs_to_mask(runs[i], n) for i in range(2)], axis=1)
        flight = runs_to_mask(fl, n)
    except (KeyError, TypeError, ValueError, IndexError) as e:
        raise ValueError(f"meta contact_schedule is malformed ({type(e).__name__}: {e})") from None
    j = np.clip(np.round(np.arange(T) / fps * sfps).astype(int), 0, n - 1)
    return stance[j], flight[j]


def schedule_meta(stance: np.ndarray, flight: np.ndarray, fps: float) -> dict:
    """The JSON form of a schedule (inverse of :func:`schedule_masks` at the same ``fps``)."""
    return {"fps": float(fps), "frames": int(stance.shape[0]),
            "stance": [[list(r) for r in stance_intervals(stance[:, i])] for i in range(2)],
            "flights": [list(r) for r in stance_intervals(flight)]}


def skate_speeds(kin: Kinematics, stance: np.ndarray, fps: float) -> np.ndarray:
    """``(T-1, 2)`` sole-corner speed (m/s) from frame ``k`` to ``k+1`` where the foot is in
    stance at both, NaN elsewhere (see the module docstring)."""
    T = kin.com.shape[0]
    out = np.full((max(T - 1, 0), 2), np.nan)
    for foot in range(2):
        c = kin.foot_corners[:, foot][:, BOTTOM]  # (T, 4, 3)
        for k in np.flatnonzero(stance[:-1, foot] & stance[1:, foot]):
            touch = (c[k, :, 2] < SLIP_TOUCH) & (c[k + 1, :, 2] < SLIP_TOUCH)
            sel = np.flatnonzero(touch) if touch.any() else [int(np.argmin(c[k, :, 2]))]
            out[k, foot] = float(np.linalg.norm(c[k + 1, sel, :2] - c[k, sel, :2], axis=1).max()) * fps
    return out


def gate_skate(kin: Kinematics, stance: np.ndarray, fps: float) -> GateResult:
    v = skate_speeds(kin, stance, fps)
    if not np.isfinite(v).any():
        return GateResult("foot_skate", True, 0.0, SKATE_MAX, "m/s (no stance frames)")
    k, foot = np.unravel_index(np.nanargmax(v), v.shape)
    worst = float(v[k, foot])
    return GateResult("foot_skate", worst < SKATE_MAX, worst, SKATE_MAX,
                      f"m/s (foot {foot}, frames {k}-{k + 1}; median {np.nanmedian(v):.4f})")


def gate_hover(kin: Kinematics, stance: np.ndarray) -> GateResult:
    low = np.where(stance, kin.foot_low(), -np.inf)
    if not stance.any():
        return GateResult("foot_hover", True, 0.0, HOVER_MAX, "m (no stance frames)")
    k, foot = np.unravel_index(np.argmax(low), low.shape)
    worst = max(0.0, float(low[k, foot]))
    return GateResult("foot_hover", worst <= HOVER_MAX, worst, HOVER_MAX,
                      f"m lowest foot point in stance (foot {foot}, frame {k})")


def near(mask: np.ndarray) -> np.ndarray:
    """``mask`` grown by one frame on each side."""
    return mask | np.r_[mask[1:], False] | np.r_[False, mask[:-1]]


def gate_schedule(contact: np.ndarray, flight: np.ndarray, stance: np.ndarray | None = None) -> GateResult:
    """Frames with both feet labelled off must be flights of the schedule, or next to one, or a
    handover where one foot's stance ends and the other's begins within a frame (a run without
    double support): there the labeller's central-difference speed marks the last stance frame
    before a lift-off and the first after a touch-down as moving."""
    tolerated = near(flight)
    if stance is not None:
        edge = [near(np.r_[False, np.diff(stance[:, f].astype(np.int8)) != 0]) for f in range(2)]
        tolerated |= edge[0] & edge[1]
    off = (np.asarray(contact) <= 0.5).all(axis=1) & ~tolerated
    frames = np.flatnonzero(off)
    shown = ", ".join(str(int(k)) for k in frames[:8]) + (" ..." if frames.size > 8 else "")
    detail = "frames with both feet labelled off outside the schedule's flights"
    detail += f": {shown}" if shown else ""
    return GateResult("contact_schedule", frames.size == 0, float(frames.size), 0.0, detail)
