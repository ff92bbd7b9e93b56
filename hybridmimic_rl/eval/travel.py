"""How far a tracking episode carried the robot along the reference's own travel.

The tracking errors of :mod:`.track` are averages; a policy that stays where it started while its
body posture follows the reference has a moderate mean anchor error and reaches the clip's end
(BeyondMimic's early terminations look at heights and orientation, not the horizontal position),
so it counts as a success. This module measures what such a rollout misses, per episode, from the
anchor's horizontal (xy) positions at its first and last live step:

* ``travel_ratio = (p_end - p_0) · (r_end - r_0) / |r_end - r_0|^2``: the robot's displacement
  projected on the reference's, as a fraction of it (1: the reference's travel; 0: stayed in
  place; defined only where the reference travels at least ``MIN_TRAVEL_M`` in the episode);
* ``final_xy_err_m = |p_end - r_end|``: the anchor's horizontal error at the episode's last live step.

The sim-to-sim table reports the same ratio for each run's two rollouts (:func:`travel_ratio_np`):
Table V's metrics compare them with each other, this compares each with the reference.
"""

from __future__ import annotations

import numpy as np
import torch

MIN_TRAVEL_M = 0.1  # an episode whose reference moves less has no travel ratio


class TravelLog:
    """The anchor's and the reference anchor's xy at each env's first and latest live step."""

    def __init__(self, env) -> None:
        self.p0, self.r0 = self._xy(env)  # right after the forced reset: the start states
        self.p, self.r = self.p0.clone(), self.r0.clone()

    @staticmethod
    def _xy(env) -> tuple[torch.Tensor, torch.Tensor]:
        return (env.sim.body_pos_w[:, 0, :2].double().clone(),
                env.ref.body_pos_w[:, 0, :2].double().clone())  # fmt: skip

    def record(self, env, live: torch.Tensor) -> None:
        """Keep the current xy of the envs still in their first episode (``live (N,)`` bool)."""
        p, r = self._xy(env)
        m = live[:, None]
        self.p, self.r = torch.where(m, p, self.p), torch.where(m, r, self.r)

    def per_episode(self) -> tuple[list[float | None], list[float]]:
        """``(travel_ratio, final_xy_err_m)`` per episode (:func:`travel_ratio_np` of its first and
        last live xy; ratio None: reference travel too short)."""
        ends = [t.cpu().numpy() for t in (self.p0, self.p, self.r0, self.r)]
        ratios = [travel_ratio_np(np.stack([p0, p]), np.stack([r0, r]))
                  for p0, p, r0, r in zip(*ends, strict=True)]
        return ratios, torch.linalg.norm(self.p - self.r, dim=-1).tolist()


def summary(ratios: list[float | None], final_err: list[float]) -> dict:
    """The set's means: ``travel_ratio`` (over the episodes that have one; None if none has),
    ``travel_episodes`` (how many have one) and ``final_xy_err_m``."""
    have = [x for x in ratios if x is not None]
    return {
        "travel_ratio": sum(have) / len(have) if have else None,
        "travel_episodes": len(have),
        "final_xy_err_m": sum(final_err) / len(final_err) if final_err else None,
    }


def headline(report: dict) -> str:
    """The one-line summary ``eval.track`` prints of a report."""
    r = {k: "–" if v is None else f"{v:.4f}" for k, v in report.items() if isinstance(v, (float, type(None)))}
    return (
        f"[track] success {report['success_rate']:.3f} (spread), {report['success_rate_from_start']:.3f} "
        f"(from phase 0) | body {r['body_pos_err_m']} m | anchor {r['anchor_pos_err_m']} m, "
        f"{r['anchor_ori_err_rad']} rad | from phase 0: travel {r['travel_ratio_from_start']} of the "
        f"reference's, final xy error {r['final_xy_err_m_from_start']} m, leg pitch amplitude "
        f"{r.get('leg_amplitude_ratio_from_start', '–')} of the reference's, joint rms "
        f"{r.get('joint_rms_err_rad_from_start', '–')} rad"
    )


def travel_ratio_np(pos: np.ndarray, ref_pos: np.ndarray) -> float | None:
    """The travel ratio of one trajectory (numpy, ``(T, >=2)`` positions, xy used) along the
    reference's over the same frames; None where the reference moves less than ``MIN_TRAVEL_M``."""
    dp, dr = pos[-1, :2] - pos[0, :2], ref_pos[-1, :2] - ref_pos[0, :2]
    ref2 = float(dr @ dr)
    return float(dp @ dr) / ref2 if ref2 >= MIN_TRAVEL_M**2 else None
