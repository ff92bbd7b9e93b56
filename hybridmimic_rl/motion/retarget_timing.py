"""Timing of a retargeted clip: human timing or Froude (dynamically similar) time scaling.

The retargeter scales space by ``s`` (T1 leg / human leg, 0.6-0.72 for the CMU subjects). Keeping
the human's clock then scales every acceleration by ``s`` too: a jump's flight falls at ``-s g``
(about -6 m/s^2), which no robot under gravity can follow. Dynamic similarity (equal Froude number
``v^2 / (g L)``) keeps accelerations when time is scaled by ``sqrt(s)``: ``t' = t sqrt(s)`` gives
``x'' = s x / s = x''``, so ballistic phases stay at ``-g`` and every speed scales by ``sqrt(s)``.

``--time-scale auto`` (the default) applies it where the human clip has a flight phase (both feet
off the floor, :func:`human_flight`): there the physics forces it. Clips without flight keep the
human timing, so a walk keeps the captured step rhythm (and the paper's clip durations); pass
``froude`` to scale them too.
"""

from __future__ import annotations

import numpy as np

from .quality import stance_intervals
from .retarget_checks import RetargetInputError

FLIGHT_CLEARANCE = 0.05  # m (human): both feet this far above their stance level = airborne
MIN_FLIGHT_S = 0.06  # s: shortest human flight phase that makes `auto` choose Froude
TIME_SCALES = ("auto", "froude", "none")


def human_flight(kp: dict[str, np.ndarray], fps: float) -> np.ndarray:
    """``(T,)`` True where both human feet are off the floor: each foot's lowest keypoint (ankle,
    toe, toe tip; heights above the floor) more than ``FLIGHT_CLEARANCE`` above its own stance
    level (5th percentile), in runs of at least ``MIN_FLIGHT_S`` (shorter ones are noise)."""
    both = np.ones(kp["hips"].shape[0], dtype=bool)
    for s in "lr":
        low = np.min([kp[f"{s}_{k}"][:, 2] for k in ("ankle", "toe", "toe_end")], axis=0)
        both &= low - np.percentile(low, 5) > FLIGHT_CLEARANCE
    n = max(1, int(round(MIN_FLIGHT_S * fps)))
    out = np.zeros_like(both)
    for a, b in stance_intervals(both):
        out[a:b] = b - a >= n
    return out


def check_time_scale(mode: str) -> str:
    """``mode`` if it is one of ``TIME_SCALES``, else :class:`RetargetInputError`."""
    if mode not in TIME_SCALES:
        raise RetargetInputError(f"time scale must be one of {', '.join(TIME_SCALES)}, got {mode!r}")
    return mode


def time_factor_for(mode: str, scale: float, flight: np.ndarray) -> float:
    """Robot-clock factor ``t' = t * factor``: ``sqrt(scale)`` for ``froude`` (and for ``auto``
    when ``flight`` has a flight frame), 1 otherwise (human timing)."""
    froude = check_time_scale(mode) == "froude" or (mode == "auto" and bool(np.any(flight)))
    return float(np.sqrt(scale)) if froude else 1.0
