"""Contact-schedule statistics of a clip's foot contact labels (what HybridMimic+FCS follows).

The paper's finding (Sec. V, Fig. 4) is that a fixed contact schedule derived from the reference
(foot height below 0.007 m) is often wrong on real mocap. These numbers show how clean or noisy
a clip's labels are, per clip:

* ``switches``: label changes per foot (left, right);
* ``min_contact_s`` / ``min_swing_s``: the shortest contact / swing interval that starts and ends
  inside the clip (intervals cut by the clip's first or last frame are left out); NaN if none;
* ``flicker``: such inner intervals (contact or swing, both feet) shorter than ``FLICKER_S``
  (60 ms): a label that flips and flips back within three 50 Hz frames is noise, not a step;
* ``slide_m``: the largest horizontal distance a point moves, within one interval labelled "in
  contact", from where it was at the interval's first frame: for :func:`schedule_stats`, the
  given sole points; for :func:`clip_contact_stats`, each bottom corner of the foot box while it
  touches the floor (the ``stance_slip`` gate), so a foot rolling about its toe edge, whose toe
  stays put, does not count as sliding;
* ``penetration_m``: the deepest point of the foot boxes below the floor (0 if none).

:func:`schedule_stats` works on plain arrays (tested on hand-made sequences);
:func:`clip_contact_stats` takes a clip and computes the foot kinematics with MuJoCo.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

FLICKER_S = 0.06


@dataclass(frozen=True)
class ContactStats:
    """See the module docstring."""

    switches: tuple[int, int]
    min_contact_s: float
    min_swing_s: float
    flicker: int
    slide_m: float
    penetration_m: float


def runs(c: np.ndarray) -> list[tuple[int, int, bool]]:
    """Maximal runs ``(a, b, value)`` (frames ``[a, b)``) of a bool vector."""
    c = np.asarray(c, dtype=bool)
    if c.size == 0:
        return []
    edges = np.flatnonzero(np.diff(c.astype(np.int8))) + 1
    starts = np.r_[0, edges]
    ends = np.r_[edges, c.size]
    return [(int(a), int(b), bool(c[a])) for a, b in zip(starts, ends, strict=True)]


def schedule_stats(
    contact: np.ndarray, fps: float, sole_xy: np.ndarray | None = None, foot_low: np.ndarray | None = None
) -> ContactStats:
    """Statistics of ``contact (T, 2)`` (0/1 or bool) at ``fps``; ``sole_xy (T, 2, 2)`` horizontal
    sole positions (for ``slide_m``, else 0) and ``foot_low (T, 2)`` lowest foot-box z (for
    ``penetration_m``, else 0)."""
    c = np.asarray(contact) > 0.5
    if c.ndim != 2 or c.shape[1] != 2:
        raise ValueError(f"contact must be (T, 2), got {c.shape}")
    T = c.shape[0]
    switches, inner_contact, inner_swing, slide = [], [], [], 0.0
    for foot in range(2):
        rr = runs(c[:, foot])
        switches.append(len(rr) - 1)
        for a, b, on in rr:
            if a > 0 and b < T:
                (inner_contact if on else inner_swing).append((b - a) / fps)
            if on and sole_xy is not None:
                d = np.linalg.norm(sole_xy[a:b, foot] - sole_xy[a, foot], axis=-1)
                slide = max(slide, float(d.max()))
    inner = inner_contact + inner_swing
    flicker = sum(1 for d in inner if d < FLICKER_S - 1e-9)
    pen = 0.0 if foot_low is None else max(0.0, float(-np.min(foot_low)))
    return ContactStats(
        switches=(switches[0], switches[1]),
        min_contact_s=min(inner_contact) if inner_contact else math.nan,
        min_swing_s=min(inner_swing) if inner_swing else math.nan,
        flicker=flicker,
        slide_m=slide,
        penetration_m=pen,
    )


def clip_contact_stats(clip) -> ContactStats:
    """:func:`schedule_stats` of a :class:`~hybridmimic_rl.motion.clip.MotionClip`'s labels, with
    its foot boxes from MuJoCo FK (:func:`.quality.kinematics`); ``slide_m`` is the
    ``stance_slip`` gate's value (touching sole corners)."""
    from dataclasses import replace

    from .quality import clip_qpos, gate_slip, kinematics

    kin = kinematics(clip_qpos(clip))
    st = schedule_stats(clip.contact, clip.fps, None, kin.foot_low())
    return replace(st, slide_m=gate_slip(kin, clip.contact).value)


def stats_row(name: str, st: ContactStats) -> str:
    """One markdown table row: name, switches L/R, shortest contact / swing (ms), flicker,
    slide (mm), penetration (mm)."""

    def ms(x: float) -> str:
        return "-" if math.isnan(x) else f"{1000 * x:.0f}"

    return (f"| {name} | {st.switches[0]} / {st.switches[1]} | {ms(st.min_contact_s)} | {ms(st.min_swing_s)} "
            f"| {st.flicker} | {1000 * st.slide_m:.1f} | {1000 * st.penetration_m:.1f} |")


TABLE_HEAD = ("| clip | switches L / R | shortest contact ms | shortest swing ms | flicker (< 60 ms) "
              "| slide in contact mm | floor penetration mm |\n|---|---|---|---|---|---|---|")
