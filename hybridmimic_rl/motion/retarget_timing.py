"""Timing of a retargeted clip: human timing or Froude (dynamically similar) time scaling.

The retargeter scales space by ``s`` (T1 leg / human leg, 0.6-0.72 for the CMU subjects). Keeping
the human's clock then scales every acceleration by ``s`` too: a jump's flight falls at ``-s g``
(about -6 m/s^2), which no robot under gravity can follow. Dynamic similarity (equal Froude number
``v^2 / (g L)``) keeps accelerations when time is scaled by ``sqrt(s)``: ``t' = t sqrt(s)`` gives
``x'' = s x / s = x''``, so ballistic phases stay at ``-g`` and every speed scales by ``sqrt(s)``.

``--time-scale auto`` (the default) applies it where the human clip has a flight phase: both feet
off the floor *and* the human CoM falling at ``-g`` (:func:`.retarget_contacts.human_flights`);
there the physics forces it. A tracking glitch or a floor-estimate artefact that lifts both feet
is not a flight and never sets the clock. Clips without flight keep the
human timing, so a walk keeps the captured step rhythm (and the paper's clip durations); pass
``froude`` to scale them too.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .retarget_checks import RetargetInputError

TIME_SCALES = ("auto", "froude", "none")


def check_time_scale(mode: str) -> str:
    """``mode`` if it is one of ``TIME_SCALES``, else :class:`RetargetInputError`."""
    if mode not in TIME_SCALES:
        raise RetargetInputError(f"time scale must be one of {', '.join(TIME_SCALES)}, got {mode!r}")
    return mode


def time_factor_for(mode: str, scale: float, has_flight: bool) -> float:
    """Robot-clock factor ``t' = t * factor``: ``sqrt(scale)`` for ``froude`` (and for ``auto``
    when the human clip has a confirmed flight), 1 otherwise (human timing)."""
    froude = check_time_scale(mode) == "froude" or (mode == "auto" and bool(has_flight))
    return float(np.sqrt(scale)) if froude else 1.0


@dataclass(frozen=True)
class Clock:
    """A monotone map between the human clock and the robot clock, piecewise linear between knots:
    ``human[i]`` s after the trim start is ``robot[i]`` s into the clip (both increasing, from 0).
    A uniform ``time_factor`` is the two knots ``(0, 0), (D, D factor)``; more knots slow some
    stretches more than others (``retarget_bvh(clock=)``)."""

    human: np.ndarray
    robot: np.ndarray

    def robot_time(self, t: np.ndarray) -> np.ndarray:
        """Robot-clock seconds of human-clock seconds ``t``."""
        return np.interp(t, self.human, self.robot)

    def human_time(self, t: np.ndarray) -> np.ndarray:
        """Human-clock seconds of robot-clock seconds ``t`` (the inverse map)."""
        return np.interp(t, self.robot, self.human)

    def summary(self) -> dict:
        """JSON form for a clip's meta: the rate range and the knots (rounded to 1e-6 s)."""
        rate = np.diff(self.robot) / np.maximum(np.diff(self.human), 1e-12)
        keep = np.r_[True, np.abs(np.diff(rate)) > 1e-9, True]  # knots where the rate changes
        return {"rate_min": float(rate.min()), "rate_max": float(rate.max()),
                "human_s": [round(float(x), 6) for x in self.human[keep]],
                "robot_s": [round(float(x), 6) for x in self.robot[keep]]}
