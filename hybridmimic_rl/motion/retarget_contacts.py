"""The contact schedule of a retargeted clip, found from the human feet.

1. **Foot heights** (:func:`foot_heights`): per foot, the lowest of ankle and toe above that
   foot's own rolling minimum (``GROUND_WINDOW``): a capture's floor seen by the skeleton solver
   shifts by centimetres between standing phases (CMU 139_06: a still foot 6 cm higher in one
   stance than in another), so "low" is judged against where this foot stood nearby.
2. **Human stance** (:func:`stance_labels`): foot low (``CONTACT_HEIGHT``) and slow
   (``CONTACT_SPEED``, more when running), stances shorter than ``MIN_STANCE`` dropped.
3. **Flights** (:func:`human_flights`, on the human clock at the BVH rate): both feet more than
   ``FLIGHT_CLEARANCE`` up for at least ``MIN_FLIGHT_S`` is a *candidate*; it is a flight only if
   the human's whole-body CoM falls at ``-g`` over it (``HUMAN_FLIGHT_TOL``, least-squares
   parabola of :func:`~.retarget_keypoints.human_com`): a floor-estimate artefact or a tracking
   glitch is not ballistic (CMU 77_12: candidates at -24 .. -41 m/s^2, 139_06: -2.6). Candidates
   overlapping a glitch are rejected as such.
4. **Schedule** (:func:`contact_schedule`): a flight grows into the frames next to it where both
   feet are off and above ``TAKE_OFF_HEIGHT`` (take-off, touch-down). Any other frame with both
   feet off is a detection gap (double support, a foot slowing before touch-down, a floor
   estimate a few cm off): every foot slower than ``FILL_SPEED`` and lower than ``FILL_HEIGHT``
   stands; if none, the foot that stood before keeps its stance until the frame where the other
   foot is the lower one, which then lands. A swing shorter than ``MIN_SWING_S`` between two
   stances of a foot (a shuffle) is merged into one stance.
"""

from __future__ import annotations

import numpy as np

from robots.t1.constants import GRAVITY

from .quality import flight_acceleration, stance_intervals
from .retarget_keypoints import human_com, rolling_min

CONTACT_HEIGHT = 0.03  # m (human) above the foot's local floor
CONTACT_SPEED = 0.25  # m/s (human), horizontal speed of the slower of ankle and toe
CONTACT_SPEED_REL = 0.15  # ... or this share of the hips' horizontal speed, if larger (running)
MIN_STANCE = 3  # frames
MIN_SWING_S = 0.12  # s: a shorter swing between two stances of a foot is a shuffle, merged into one stance
TAKE_OFF_HEIGHT = 0.015  # m (human): both feet this far up next to a flight belong to it
FLIGHT_CLEARANCE = 0.05  # m (human): both feet this far above their local floor = airborne
FILL_SPEED = 1.0  # m/s (human): a foot faster than this is not standing
FILL_HEIGHT = 0.08  # m (human): a slow foot lower than this above its local floor, in a gap, stands
MIN_FLIGHT_S = 0.02  # s: shortest human flight candidate
JUDGE_S = 0.1  # s: a candidate this long must show a ballistic human CoM
HUMAN_FLIGHT_TOL = 0.4  # |a + g| / g of the human CoM over a candidate (marker noise, segment model)


def foot_heights(kp: dict[str, np.ndarray], fps: float, keys: tuple[str, ...] = ("ankle", "toe")
                 ) -> np.ndarray:
    """``(T, 2)`` per foot: the lowest of ``keys`` above that foot's rolling minimum."""
    out = []
    for s in "lr":
        low = np.min([kp[f"{s}_{k}"][:, 2] for k in keys], axis=0)
        out.append(low - rolling_min(low, fps))
    return np.stack(out, axis=1)


def drop_short(c: np.ndarray, n: int) -> np.ndarray:
    """``c (T,)`` bool with the True runs shorter than ``n`` frames set False."""
    c = c.copy()
    for a, b in stance_intervals(c):
        if b - a < n:
            c[a:b] = False
    return c


def horizontal_speed(x: np.ndarray, fps: float) -> np.ndarray:
    """``(T,)`` horizontal speed of a keypoint path ``(T, 3)`` (central differences)."""
    return np.linalg.norm(np.gradient(x[:, :2], 1.0 / fps, axis=0), axis=1)


def stance_labels(kp: dict[str, np.ndarray], fps: float) -> np.ndarray:
    """``(T,2)`` bool human foot contacts: foot low above its local floor and slow (the slower
    of ankle and toe below ``CONTACT_SPEED``, or below ``CONTACT_SPEED_REL`` of the hips' speed:
    a running stance foot's ankle rolls over the forefoot at 0.3-0.6 m/s)."""
    T = kp["hips"].shape[0]
    h = foot_heights(kp, fps)
    limit = np.maximum(CONTACT_SPEED, CONTACT_SPEED_REL * horizontal_speed(kp["hips"], fps))
    out = np.zeros((T, 2), dtype=bool)
    for i, s in enumerate("lr"):
        v = np.minimum(horizontal_speed(kp[f"{s}_ankle"], fps), horizontal_speed(kp[f"{s}_toe"], fps))
        c = (h[:, i] < CONTACT_HEIGHT) & (v < limit)
        if T > 2:  # one-sided speed at the clip ends: take the neighbour's label
            c[0], c[-1] = c[1], c[-2]
        out[:, i] = drop_short(c, MIN_STANCE)
    return out


def foot_speeds(kp: dict[str, np.ndarray], fps: float) -> np.ndarray:
    """``(T, 2)`` per foot: the horizontal speed of the slower of ankle and toe."""
    return np.stack([np.minimum(horizontal_speed(kp[f"{s}_ankle"], fps),
                                horizontal_speed(kp[f"{s}_toe"], fps)) for s in "lr"], axis=1)


def airborne(kp: dict[str, np.ndarray], fps: float) -> np.ndarray:
    """``(T,)`` True where neither foot stands (:func:`stance_labels`) and each is clear of the
    floor: more than ``FLIGHT_CLEARANCE`` up, or more than ``CONTACT_HEIGHT`` up and faster than
    ``FILL_SPEED`` (a running foot leaving the floor)."""
    h = foot_heights(kp, fps, ("ankle", "toe", "toe_end"))
    clear = (h > FLIGHT_CLEARANCE) | ((h > CONTACT_HEIGHT) & (foot_speeds(kp, fps) > FILL_SPEED))
    return ~stance_labels(kp, fps).any(axis=1) & clear.all(axis=1)


def flight_candidates(kp: dict[str, np.ndarray], fps: float) -> list[tuple[int, int]]:
    """Runs ``[a, b)`` of :func:`airborne` frames at least ``MIN_FLIGHT_S`` long."""
    n = max(1, int(round(MIN_FLIGHT_S * fps)))
    return [(a, b) for a, b in stance_intervals(airborne(kp, fps)) if b - a >= n]


def human_flights(kp: dict[str, np.ndarray], fps: float, glitch: np.ndarray | None = None
                  ) -> tuple[list[dict], list[dict]]:
    """Flights (confirmed) and rejected candidates of keypoints at ``fps`` (the human clock), each
    ``{"s": [t0, t1], "com_acc": a, "why": ...}`` with times from the first keypoint frame. A
    candidate of ``JUDGE_S`` or more is a flight if the human CoM falls at ``-g`` over it
    (``com_acc``: parabola fit over its interior frames); a shorter one (a run's flight) is too
    short for the CoM estimate and is a flight if both feet move faster than ``FILL_SPEED`` on
    average over it (a still foot a few cm above a badly estimated floor is standing).
    ``glitch (T,)``: frames next to a tracking glitch; a candidate there is rejected."""
    com_z = human_com(kp)[:, 2]
    speed = foot_speeds(kp, fps)
    ok, bad = [], []
    for a, b in flight_candidates(kp, fps):
        long = (b - a) / fps >= JUDGE_S
        acc = flight_acceleration(com_z, fps, a, b) if long else float("nan")
        rec = {"s": [a / fps, b / fps], "com_acc": acc}
        if glitch is not None and glitch[max(0, a - 1) : b + 1].any():
            bad.append({**rec, "why": "tracking glitch"})
        elif long and not abs(acc + GRAVITY) <= HUMAN_FLIGHT_TOL * GRAVITY:
            bad.append({**rec, "why": f"CoM not ballistic ({acc:.1f} m/s^2)"})
        elif not long and not (speed[a:b].mean(axis=0) > FILL_SPEED).all():
            bad.append({**rec, "why": "short, feet slow: standing"})
        else:
            ok.append({**rec, "why": "ballistic" if long else "short (a run's flight)"})
    return ok, bad


def flight_frames(flights: list[dict], T: int, fps: float, time_factor: float) -> np.ndarray:
    """``(T,)`` bool: output frames (robot clock ``t' = t * time_factor`` at ``fps``) inside a flight."""
    t = np.arange(T) / fps
    out = np.zeros(T, dtype=bool)
    for f in flights:
        t0, t1 = (x * time_factor for x in f["s"])
        out |= (t >= t0) & (t < t1)
    return out


def grow_flights(flight: np.ndarray, up: np.ndarray) -> np.ndarray:
    """``flight (T,)`` grown frame by frame into the neighbouring frames where ``up`` (both feet
    off and above ``TAKE_OFF_HEIGHT``): the take-off and touch-down frames before the feet are
    ``FLIGHT_CLEARANCE`` up belong to the flight, not to a stance."""
    out = flight.copy()
    for a, b in stance_intervals(flight):
        k = a - 1
        while k >= 0 and up[k] and not out[k]:
            out[k] = True
            k -= 1
        k = b
        while k < out.shape[0] and up[k] and not out[k]:
            out[k] = True
            k += 1
    return out


def contact_schedule(kp: dict[str, np.ndarray], fps: float, flight: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    """``(stance (T,2), flight (T,))`` of keypoints at ``fps``: the human stance with the gaps
    filled (module docstring); ``flight``: frames of confirmed flights."""
    st = stance_labels(kp, fps)
    h = foot_heights(kp, fps)
    slow = foot_speeds(kp, fps) < FILL_SPEED
    T = st.shape[0]
    flight = grow_flights(flight & ~st.any(axis=1), ~st.any(axis=1) & (h > TAKE_OFF_HEIGHT).all(axis=1))
    gaps = ~st.any(axis=1) & ~flight
    standing = slow & (h < FILL_HEIGHT)
    for a, b in stance_intervals(gaps):
        before = [f for f in range(2) if a > 0 and st[a - 1, f]]
        after = [f for f in range(2) if b < T and st[b, f]]
        lift = before[0] if before else None
        land = after[0] if after else None
        if lift is None or land is None or lift == land:
            lift = land = lift if lift is not None else land
        for k in range(a, b):
            if standing[k].any():  # every foot that stands still near the floor is on it
                st[k] |= standing[k]
            elif lift is None:  # no stance next to the gap: the lower foot stands
                st[k, int(np.argmin(h[k]))] = True
            else:  # the foot that stood, until the one that lands next is the lower one
                st[k, land if k >= first_lower(h, a, b, lift, land) else lift] = True
    n = max(1, int(round(MIN_SWING_S * fps)))
    for f in range(2):  # a foot that leaves the floor for less than MIN_SWING_S shuffles: it stands
        for a, b in stance_intervals(~st[:, f]):
            if 0 < a and b < T and b - a < n and not flight[a:b].any():
                st[a:b, f] = True
    return st, ~st.any(axis=1)


def first_lower(h: np.ndarray, a: int, b: int, lift: int, land: int) -> int:
    """First frame of ``[a, b)`` where foot ``land`` is not higher than foot ``lift`` (``b`` if
    none)."""
    lower = np.flatnonzero(h[a:b, land] <= h[a:b, lift])
    return a + int(lower[0]) if lower.size else b
