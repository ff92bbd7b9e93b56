"""Flight gates, judged frame by frame: while both feet are labelled off the floor (and no other
geom touches it), nothing but gravity acts on the robot, so its CoM must fall at ``-g`` on every
frame, not only on average.

A flight is a run ``[a, b)`` of such frames. The CoM vertical acceleration of frame ``k`` is the
central second difference (:func:`.kin.com_z_acc`), which spans ``[t_{k-1}, t_{k+1}]``; the
take-off happened before frame ``a`` and the touch-down after ``b - 1``, so the **interior** frames
``a+1 .. b-2`` are the ones whose acceleration lies wholly in the air. Per flight:

* ``flight_gravity``: the median of the interior accelerations is ``-g`` within
  ``FLIGHT_MEDIAN_TOL`` (relative), for every flight;
* ``flight_spread``: every interior frame is ``-g`` within ``FLIGHT_FRAME_TOL`` (relative): a CoM
  that rises at +5 m/s^2 on one frame and falls at -20 on the next is not ballistic, whatever its
  median or its least-squares parabola says.

A flight with no interior frame (one or two frames) cannot be judged at this rate; it is listed in
the detail. A flight that overlaps a tracking glitch (:mod:`.glitches`) is not judged as a flight:
the detail says "glitch", and the ``glitch`` gate fails. :func:`flight_acceleration` (the old
least-squares parabola) is kept for reports.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robots.t1.constants import FOOT_GEOMS, GRAVITY

from .kin import TOUCH_Z, GateResult, Kinematics, com_z_acc, stance_intervals

FLIGHT_MEDIAN_TOL = 0.15  # |median(a_z) + g| / g per flight
FLIGHT_FRAME_TOL = 0.5  # |a_z + g| / g on every interior frame


@dataclass(frozen=True)
class Flight:
    """One flight ``[a, b)`` and the CoM vertical accelerations of its interior frames."""

    a: int
    b: int
    acc: np.ndarray  # (b - a - 2,) or empty
    glitch: bool = False

    @property
    def judged(self) -> bool:
        return self.acc.size > 0 and not self.glitch

    @property
    def median(self) -> float:
        return float(np.median(self.acc)) if self.acc.size else float("nan")

    def median_error(self) -> float:
        return abs(self.median + GRAVITY) / GRAVITY

    def frame_error(self) -> float:
        return float(np.max(np.abs(self.acc + GRAVITY)) / GRAVITY) if self.acc.size else float("nan")

    def describe(self) -> str:
        where = f"frames {self.a}-{self.b - 1}"
        if self.glitch:
            return f"{where}: glitch, not a flight"
        if not self.acc.size:
            return f"{where}: too short to judge ({self.b - self.a} frames)"
        return (f"{where}: median {self.median:.2f} m/s^2, per frame {self.acc.max():+.1f} .. "
                f"{self.acc.min():+.1f}")


def flight_mask(kin: Kinematics, contact: np.ndarray) -> np.ndarray:
    """``(T,)`` True where both feet are labelled off and no other robot geom is within
    ``TOUCH_Z`` of the floor (a kneeling knee carries the body: no flight)."""
    others = [i for i, n in enumerate(kin.geom_names) if n not in FOOT_GEOMS]
    supported = (kin.geom_low[:, others] <= TOUCH_Z).any(axis=1)
    return (np.asarray(contact) <= 0.5).all(axis=1) & ~supported


def flights(com_z: np.ndarray, flight: np.ndarray, fps: float, glitch_frames: np.ndarray | None = None
            ) -> list[Flight]:
    """The flights of the mask ``flight (T,)`` with their interior accelerations; a flight with a
    frame in ``glitch_frames (T,) bool`` is marked ``glitch``."""
    acc = com_z_acc(np.asarray(com_z, dtype=np.float64), fps)
    out = []
    for a, b in stance_intervals(flight):
        glitch = bool(glitch_frames is not None and glitch_frames[max(0, a - 1) : b + 1].any())
        out.append(Flight(a, b, acc[a + 1 : b - 1] if b - a >= 3 else np.zeros(0), glitch))
    return out


def flight_gates(found: list[Flight]) -> list[GateResult]:
    """``flight_gravity`` and ``flight_spread`` over the judged flights; none if the clip has no
    flight (a flight too short to judge, or a glitch, is only listed in the detail)."""
    if not found:
        return []
    judged = [f for f in found if f.judged]
    short = sum(1 for f in found if not f.acc.size and not f.glitch)
    glitch = [f.describe() for f in found if f.glitch]
    count = (f"{len(found)} flights: {len(judged)} judged, {short} too short to judge"
             + (f", {len(glitch)} glitches ({'; '.join(glitch[:2])})" if glitch else ""))
    if not judged:
        return [GateResult("flight_gravity", True, 0.0, FLIGHT_MEDIAN_TOL, f"nothing to judge: {count}")]
    med = max(judged, key=Flight.median_error)
    spread = max(judged, key=Flight.frame_error)
    return [
        GateResult("flight_gravity", med.median_error() <= FLIGHT_MEDIAN_TOL, med.median_error(),
                   FLIGHT_MEDIAN_TOL, f"|median a_z + g| / g, worst {med.describe()}; {count}"),
        GateResult("flight_spread", spread.frame_error() <= FLIGHT_FRAME_TOL, spread.frame_error(),
                   FLIGHT_FRAME_TOL, f"max |a_z + g| / g on a frame, worst {spread.describe()}"),
    ]


def flight_acceleration(z: np.ndarray, fps: float, a: int, b: int) -> float:
    """Vertical acceleration of ``z`` over the flight ``[a, b)``: ``2 c_2`` of the least-squares
    parabola ``c_0 + c_1 t + c_2 t^2`` through frames ``a+1 .. b-2`` (for reports; the gates
    judge frame by frame)."""
    k = np.arange(a + 1, b - 1)
    t = (k - k[0]) / fps
    c2 = np.polyfit(t, z[k], 2)[0]
    return float(2.0 * c2)
