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


def check_slow(slow: object) -> float:
    """``slow`` as a float if it is a finite number >= 1, else :class:`RetargetInputError`. It slows
    the robot clock on top of the timing mode (``t' = t * time_factor_for(...) * slow``): every speed
    divided by ``slow``, every acceleration by ``slow^2``; a flight, made ballistic afterwards by the
    flight edit, lasts ``slow`` times longer (docs/MOTIONS.md, ``run_circle_cmu``)."""
    try:
        value = float(slow)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise RetargetInputError(f"slow-down factor must be a number >= 1, got {slow!r}") from None
    if not np.isfinite(value) or value < 1.0:
        raise RetargetInputError(f"slow-down factor must be a finite number >= 1, got {slow!r}")
    return value
