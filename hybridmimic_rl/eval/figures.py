"""The paper's Figs. 3-5 as PNGs from the deploy rollout (run 0 of each Table V cell).

* Fig. 3 (``fig3_<task>.png``): the projected base position p̂ — the base position projected onto
  the line from the reference's start to its end position (the direction of travel) — of the
  training-env rollout q_train (dashed) and the deploy rollout q_eval (solid) per variant, and of
  the reference. A clip that travels less than :data:`MIN_TRAVEL` has no direction of travel; the
  reference's initial heading is used instead and the axis label says so.
* Fig. 4 (``fig4_<task>.png``): the left foot's vertical ground reaction force per variant: the
  simulated one (MuJoCo contact forces of the deploy loop) and, for hybrid variants, the
  controller's F*_z (eq. 12). Shaded, as in the paper's caption: for HybridMimic where its
  learned ``w_left > 0``; for the FCS variants where their fixed contact schedule says contact
  (the reference foot height below ``fcs_contact_height``, 0.007 m); for BeyondMimic (no w) where
  the clip's contact label does.
* Fig. 5 (``fig5_<task>.png``): left and right knee-pitch torques per variant: applied (the
  joint torque MuJoCo applied, motor strength included), u_FF (hybrid variants) and u_ref (the
  variants whose policy outputs it: HybridMimic and HybridMimic+FCS; FCS-RTC has none), shaded
  as Fig. 4 for that foot.

Legends sit to the right of the axes, off the curves.
Matplotlib's object API only (no pyplot, no global backend change).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from hybridmimic_rl.envs.actions import action_terms
from hybridmimic_rl.envs.variants import get_variant
from hybridmimic_rl.math.quat_np import quat_to_matrix
from robots.t1.constants import JOINT_NAMES

MIN_TRAVEL = 0.05  # m: below this start-to-end distance the clip has no direction of travel
KNEES = ("Left_Knee_Pitch", "Right_Knee_Pitch")
COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")


def travel_direction(ref_pos: np.ndarray, ref_quat0: np.ndarray) -> tuple[np.ndarray, str]:
    """Unit horizontal direction of travel of the reference and what it is (for the figure)."""
    d = (ref_pos[-1] - ref_pos[0])[:2]
    if np.linalg.norm(d) >= MIN_TRAVEL:
        return d / np.linalg.norm(d), "p̂: base position projected on the reference's start → end line"
    x = quat_to_matrix(ref_quat0[None])[0][:2, 0]
    what = f"p̂: base position along the reference's initial heading (the clip travels < {MIN_TRAVEL} m)"
    return x / np.linalg.norm(x), what


def shade(ax, t: np.ndarray, on: np.ndarray, color: str = "0.85") -> None:
    """Shade the time spans where ``on`` holds."""
    on = np.asarray(on, dtype=bool)
    if not on.any():
        return
    edges = np.flatnonzero(np.diff(np.concatenate([[0], on.astype(int), [0]])))
    dt = t[1] - t[0] if len(t) > 1 else 0.0
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        ax.axvspan(t[a], t[b - 1] + dt, color=color, lw=0)


def contact_shading(phys: dict, variant: str, foot: int) -> tuple[np.ndarray, str]:
    """What is shaded for one foot, and its legend text: HybridMimic's learned ``w_i > 0``; for
    FCS variants their fixed schedule (the deploy loop's reference contact: reference foot height
    below ``fcs_contact_height``, the paper's Fig. 4 caption); for BeyondMimic the clip's label."""
    v = get_variant(variant)
    side = "left" if foot == 0 else "right"
    if v.hybrid and v.learned_contact:
        return phys["w"][:, foot] > 0, f"w_{side} > 0"
    if v.hybrid:
        return phys["ref_contact"][:, foot] > 0.5, "FCS schedule: contact (reference foot height)"
    return phys["ref_contact"][:, foot] > 0.5, "clip contact label"


def has_u_ref(variant: str) -> bool:
    """Whether the variant's policy outputs u_ref (not BeyondMimic, not FCS-RTC: paper Sec. V (iv))."""
    return any(name == "u_ref" for name, _ in action_terms(variant))


def outside_legend(ax, fontsize: float = 8) -> None:
    """The legend to the right of the axes, off the curves (constrained layout makes room)."""
    ax.legend(fontsize=fontsize, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)


def fig3(task: str, entries: list, path: Path) -> Path:
    """Fig. 3 of one task written to ``path`` (:func:`fig3_figure`)."""
    fig3_figure(task, entries).savefig(path, dpi=120)
    return path


def fig3_figure(task: str, entries: list) -> Figure:
    fig = Figure(figsize=(10, 4.5), layout="constrained")
    ax = fig.add_subplot()
    tr0 = entries[0][2]
    u, what = travel_direction(tr0.ref.pos, tr0.ref.quat[0])
    p0 = tr0.ref.pos[0, :2]

    def proj(pos: np.ndarray) -> np.ndarray:
        return (pos[:, :2] - p0) @ u

    ax.plot(tr0.time, proj(tr0.ref.pos), "k:", label="reference")
    for k, (label, _variant, tr) in enumerate(entries):
        c = COLORS[k % len(COLORS)]
        ax.plot(tr.time[: len(tr.train.pos)], proj(tr.train.pos), "--", color=c, label=f"{label} q_train")
        if tr.deploy is None:
            ax.plot([], [], color=c, label=f"{label} q_eval: run 0 blew up, not shown")
        else:
            ax.plot(tr.deploy.time, proj(tr.deploy.base.pos), "-", color=c, label=f"{label} q_eval")
    ax.set(
        xlabel="time (s)",
        ylabel="p̂ (m)",
        title=f"Fig. 3: base trajectory along the direction of travel — {task}\n{what}",
    )
    outside_legend(ax)
    return fig


def fig4(task: str, entries: list, path: Path) -> Path:
    """Fig. 4 of one task written to ``path`` (:func:`fig4_figure`)."""
    fig4_figure(task, entries).savefig(path, dpi=120)
    return path


def fig4_figure(task: str, entries: list) -> Figure:
    fig = Figure(figsize=(10, 2.6 * len(entries)), layout="constrained")
    axes = fig.subplots(len(entries), 1, squeeze=False)[:, 0]
    for ax, (label, variant, tr) in zip(axes, entries, strict=True):
        ax.set(ylabel="left foot F_z (N)", title=f"{label}")
        if tr.deploy is None:
            ax.set_title(f"{label}: run 0 blew up, nothing to show")
            continue
        ph = tr.deploy.physics
        on, what = contact_shading(ph, variant, 0)
        shade(ax, ph["time"], on)
        ax.plot(ph["time"], ph["grf_z"][:, 0], color="tab:blue", label="simulated (MuJoCo contact)")
        if get_variant(variant).hybrid:
            ax.plot(ph["time"], ph["F_star"][:, 0, 2], color="tab:red", lw=1, label="controller F*_z")
        ax.plot([], [], color="0.85", lw=6, label=f"shaded: {what}")
        outside_legend(ax)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(f"Fig. 4: left-foot vertical ground reaction force — {task}")
    return fig


def fig5(task: str, entries: list, path: Path) -> Path:
    """Fig. 5 of one task written to ``path`` (:func:`fig5_figure`)."""
    fig5_figure(task, entries).savefig(path, dpi=120)
    return path


def fig5_figure(task: str, entries: list) -> Figure:
    fig = Figure(figsize=(13, 2.6 * len(entries)), layout="constrained")
    axes = fig.subplots(len(entries), 2, squeeze=False)
    for row, (label, variant, tr) in zip(axes, entries, strict=True):
        for foot, (ax, joint) in enumerate(zip(row, KNEES, strict=True)):
            ax.set(ylabel="torque (N m)", title=f"{label}: {joint}")
            if tr.deploy is None:
                ax.set_title(f"{label}: run 0 blew up, nothing to show")
                continue
            ph, j = tr.deploy.physics, JOINT_NAMES.index(joint)
            on, what = contact_shading(ph, variant, foot)
            shade(ax, ph["time"], on)
            ax.plot(ph["time"], ph["tau"][:, j], color="k", lw=1.2, label="applied")
            if get_variant(variant).hybrid:
                ax.plot(ph["time"], ph["u_ff"][:, j], color="tab:red", lw=1, label="u_FF")
            if has_u_ref(variant):
                ax.plot(ph["time"], ph["u_ref"][:, j], color="tab:green", lw=1, label="u_ref")
            what = what.replace("w_left", "w_i").replace("w_right", "w_i")  # the row's legend: both knees
            ax.plot([], [], color="0.85", lw=6, label=f"shaded: {what}")
            if foot == 1:  # one legend per row, right of the right knee's axes
                outside_legend(ax, 7)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    fig.suptitle(f"Fig. 5: knee-pitch torques (applied, u_FF; u_ref where the policy outputs it) — {task}")
    return fig


FIGURES = ((3, fig3), (4, fig4), (5, fig5))


def figure_names(task: str) -> list[str]:
    """The file names of one task's Figs. 3-5 (``fig<n>_<task>.png``, the task made file-safe)."""
    safe = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in task)
    return [f"fig{n}_{safe}.png" for n, _ in FIGURES]


def task_figures(task: str, entries: list, out_dir: Path) -> list[Path]:
    """Figs. 3-5 of one task; ``entries``: ``(label, variant, Traces)`` per cell, table order."""
    names = figure_names(task)
    return [f(task, entries, out_dir / name) for (_, f), name in zip(FIGURES, names, strict=True)]
