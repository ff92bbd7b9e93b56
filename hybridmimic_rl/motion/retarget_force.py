"""The floor only pushes: a CoM height path whose vertical contact force ``m (g + z_ddot)`` is at
least ``FORCE_MIN`` of the weight, changed from the retarget's by lowering it only.

A kinematic retarget's CoM height dips wherever a pinned stance leg runs out of reach (the pelvis
is lowered, :func:`.retarget_targets.lower_to_reach`, and springs back after the lift-off): the CoM
then starts down faster than ``g``, which no floor can do (the ``vertical_force`` gate,
:mod:`.quality.gates`). Of all height paths ``z <= z0`` with ``z_ddot >= -a``, ``a = (1 -
FORCE_MIN) g``, on a run of frames, the pointwise highest (so the closest to ``z0`` in every norm)
is ``H(z0 + a t^2 / 2) - a t^2 / 2``, ``H`` the greatest convex minorant (the lower convex hull,
linear between its vertices): ``z + a t^2 / 2`` is convex exactly when ``z``'s second differences
are at least ``-a``. The CoM starts down earlier and no faster than ``a`` instead of dropping on
one frame; lowering only keeps every pinned sole within the leg's reach (a lower hip reaches
further down). The change is local: bridging a drop of ``d`` takes about ``sqrt(2 d / a)``.
"""

from __future__ import annotations

import numpy as np

from robots.t1.constants import GRAVITY

from .quality import stance_intervals

FORCE_MIN = 0.3  # weights: the least vertical force of the height target (the gate asks >= -0.05;
# the IK tracks the CoM to about a mm, and 0.1 mm of second difference is 0.025 weight at 50 fps)


def lower_convex_hull(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``(n,)`` the greatest convex minorant of the points ``(t, y)`` (``t`` increasing) at ``t``."""
    hull: list[int] = []
    for i in range(t.shape[0]):
        while len(hull) >= 2:
            a, b = hull[-2], hull[-1]
            if (y[b] - y[a]) * (t[i] - t[a]) >= (y[i] - y[a]) * (t[b] - t[a]):  # b on or above a-i
                hull.pop()
            else:
                break
        hull.append(i)
    return np.interp(t, t[hull], y[hull])


def pushing_height(z: np.ndarray, fps: float, free: np.ndarray | None = None,
                   force_min: float = FORCE_MIN) -> np.ndarray:
    """``(T,)``: the highest height path ``<= z`` whose central second differences are at least
    ``-(1 - force_min) g`` on every run of frames where ``free`` is False (the module docstring);
    ``free (T,)`` True frames (flights and their blends, which the flight edit makes ballistic) are
    left as they are."""
    z = np.asarray(z, dtype=np.float64)
    out = z.copy()
    a = (1.0 - force_min) * GRAVITY
    judged = np.ones(z.shape[0], dtype=bool) if free is None else ~np.asarray(free, dtype=bool)
    for lo, hi in stance_intervals(judged):
        if hi - lo < 3:
            continue
        t = np.arange(hi - lo) / fps
        out[lo:hi] = lower_convex_hull(t, z[lo:hi] + 0.5 * a * t**2) - 0.5 * a * t**2
    return np.minimum(out, z)
