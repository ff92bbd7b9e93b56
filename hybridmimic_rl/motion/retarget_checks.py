"""Input checks of the BVH retargeter (:mod:`.retarget`), run before any heavy work.

Each check raises :class:`RetargetInputError` (a ``ValueError``) whose message is one line naming
the file and the problem; the command line prints it and exits with code 2 without writing.

* skeleton: every joint the retargeter maps (``retarget.HUMAN``) exists, and the toe joints carry
  an End Site (the toe tip is a keypoint);
* frame rate of the BVH (``1 / Frame Time``) within ``[MIN_RATE, MAX_RATE]``;
* trim window ``[start, end)`` inside the clip and at least two output frames long;
* upright actor: the trunk (hips -> neck) points up in every frame used (not upside down);
* actor on the ground: some foot point comes within ``FLOOR_TOL`` of the BVH floor (``y = 0``),
  and the floor estimate under the actor varies by at most ``FLOOR_DRIFT_MAX`` over the frames
  used (stairs, a ledge, or feet off the floor for more than the estimator's window).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .bvh import BVHMotion
from .resample import MAX_RATE, MIN_RATE

FLOOR_TOL = 0.3  # m: lowest foot point of the clip vs the BVH floor y = 0 (capture floors drift ~0.1 m)
FLOOR_DRIFT_MAX = 0.25  # m: range of the rolling floor estimate over the frames used


class RetargetInputError(ValueError):
    """A BVH file or a retarget setting the retargeter cannot use (one-line message)."""


def check_skeleton(motion: BVHMotion, mapped: Mapping[str, str], toes: tuple[str, ...]) -> None:
    """All ``mapped`` joint names present, and the ``toes`` joints with an End Site."""
    missing = [v for v in mapped.values() if v not in motion.names]
    if missing:
        raise RetargetInputError(
            f"{motion.path}: skeleton lacks joint(s) {', '.join(repr(m) for m in missing)} that the "
            f"retargeter maps (it needs the CMU/cgspeed names {', '.join(mapped.values())})"
        )
    no_end = [t for t in toes if motion.joints[motion.index(t)].end_site is None]
    if no_end:
        raise RetargetInputError(
            f"{motion.path}: joint(s) {', '.join(repr(t) for t in no_end)} need an End Site (the toe tip)"
        )


def check_source_rate(motion: BVHMotion) -> float:
    """The BVH frame rate, refused outside ``[MIN_RATE, MAX_RATE]`` Hz."""
    fps = motion.fps
    if not (MIN_RATE <= fps <= MAX_RATE):
        raise RetargetInputError(
            f"{motion.path}: Frame Time {motion.frame_time:g} s is {fps:.6g} fps; expected a rate "
            f"between {MIN_RATE:g} and {MAX_RATE:g} fps"
        )
    return fps


def check_trim(path: str, duration: float, start: float | None, end: float | None) -> tuple[float, float]:
    """``(start, end)`` seconds of the action (BVH frame 1 is t = 0), defaults the whole clip."""
    s = 0.0 if start is None else float(start)
    e = duration if end is None else float(end)
    if not (np.isfinite(s) and np.isfinite(e) and 0.0 <= s < e <= duration + 1e-9):
        raise RetargetInputError(
            f"{path}: trim window start={s:g} s, end={e:g} s is not inside the clip's "
            f"0-{duration:g} s (need 0 <= start < end <= duration)"
        )
    return s, min(e, duration)


def check_upright(path: str, hips: np.ndarray, neck: np.ndarray, first_frame: int) -> None:
    """The trunk axis ``neck - hips`` (Z-up, ``(T,3)``) points up in every frame."""
    down = np.flatnonzero(neck[:, 2] - hips[:, 2] <= 0.0)
    if down.size:
        raise RetargetInputError(
            f"{path}: actor upside down (head at or below the hips) in {down.size} of {len(hips)} "
            f"frames, first at BVH frame {first_frame + int(down[0])}; the retargeter needs an upright actor"
        )


def check_on_ground(path: str, lowest: np.ndarray, ground: np.ndarray) -> None:
    """``lowest (T,)``: lowest foot point per frame (m above the BVH floor); ``ground (T,)`` the
    rolling floor estimate. Refuses an actor that never stands on the floor."""
    m = float(lowest.min())
    if abs(m) > FLOOR_TOL:
        where = "above" if m > 0 else "below"
        raise RetargetInputError(
            f"{path}: actor off the ground: the lowest foot point of the clip is {abs(m):.2f} m "
            f"{where} the BVH floor (y = 0), more than {FLOOR_TOL:g} m"
        )
    drift = float(ground.max() - ground.min())
    if drift > FLOOR_DRIFT_MAX:
        raise RetargetInputError(
            f"{path}: the floor under the actor varies by {drift:.2f} m over the clip (more than "
            f"{FLOOR_DRIFT_MAX:g} m): stairs, a ledge, or the feet off the floor for too long"
        )
