"""The paper's own sim-to-sim Table V numbers, to print beside ours (``eval.sim2sim --table``).

Transcribed from ``paper/hybridmimic.tex``, table ``tab:sim2sim_tracking_stats``, "Sim-to-Sim
Results": per task and variant the five metrics (a)-(e) as the paper prints them, mean and std
strings with the paper's own digits. The paper's pair of simulators is Isaac Lab (training, 256
trajectories) → MuJoCo; ours is MuJoCo-Warp / MuJoCo C with the shifts of
:mod:`hybridmimic_rl.eval.shifts`, so a paper row is a reference point, not a cell of the same
experiment: it takes no part in the bold / underline marks.

Keys: the task is the stem of the clip the Table V tasks use by default (``walk_to_kneel``,
``run_circle``, ``jump``: :func:`hybridmimic_rl.eval.table.task_name`), the variant the env's
variant name (:data:`hybridmimic_rl.eval.table.VARIANT_LABELS`).
"""

from __future__ import annotations

# (Base Final Position, Base Mean Position, Base Mean Orientation, Base Velocity, Base Angular
# Velocity) errors, each (mean, std) as printed: Table V, "Sim-to-Sim Results".
PAPER_SIM2SIM: dict[str, dict[str, tuple[tuple[str, str], ...]]] = {
    "walk_to_kneel": {
        "beyondmimic": (("0.4739", "0.031"), ("0.3344", "0.021"), ("0.1577", "0.012"),
                        ("0.1331", "0.004"), ("0.2881", "0.007")),
        "hybrid_fcs": (("0.6824", "0.021"), ("0.4768", "0.014"), ("0.2356", "0.007"),
                       ("0.1291", "0.002"), ("0.3021", "0.004")),
        "hybrid_fcs_rtc": (("0.3641", "0.015"), ("0.2633", "0.013"), ("0.1513", "0.006"),
                           ("0.1202", "0.004"), ("0.2679", "0.007")),
        "hybrid": (("0.3455", "0.011"), ("0.2366", "0.008"), ("0.1576", "0.003"),
                   ("0.1105", "0.001"), ("0.2285", "0.002")),
    },
    "run_circle": {
        "beyondmimic": (("0.3435", "0.008"), ("0.2653", "0.007"), ("0.1597", "0.005"),
                        ("0.1985", "0.002"), ("0.3961", "0.002")),
        "hybrid_fcs": (("0.5626", "0.042"), ("0.2930", "0.031"), ("0.1757", "0.013"),
                       ("0.2066", "0.003"), ("0.5064", "0.004")),
        "hybrid_fcs_rtc": (("1.8963", "0.009"), ("0.7606", "0.009"), ("0.4071", "0.005"),
                           ("0.4894", "0.000"), ("0.8870", "0.001")),
        "hybrid": (("0.3289", "0.012"), ("0.2622", "0.010"), ("0.1413", "0.009"),
                   ("0.1497", "0.001"), ("0.3711", "0.004")),
    },
    "jump": {
        "beyondmimic": (("0.4670", "0.018"), ("0.2794", "0.010"), ("0.2827", "0.006"),
                        ("0.5346", "0.001"), ("1.4305", "0.002")),
        "hybrid_fcs": (("0.3771", "0.012"), ("0.2225", "0.007"), ("0.1518", "0.004"),
                       ("0.2168", "0.001"), ("0.5657", "0.002")),
        "hybrid_fcs_rtc": (("0.3571", "0.009"), ("0.1929", "0.006"), ("0.1253", "0.004"),
                           ("0.1957", "0.000"), ("0.4566", "0.002")),
        "hybrid": (("0.3926", "0.017"), ("0.2217", "0.009"), ("0.1521", "0.005"),
                   ("0.2306", "0.002"), ("0.5548", "0.003")),
    },
}  # fmt: skip


def paper_rows(task: str, variants: list[str]) -> list[tuple[str, tuple[tuple[str, str], ...]]]:
    """The paper's rows of ``task`` for the given variants, in that order: ``(variant, metrics)``
    for each variant the paper reports on that task; empty for a task the paper has no sim-to-sim
    row of (e.g. ``walk``, whose paper numbers are sim-to-real)."""
    table = PAPER_SIM2SIM.get(task, {})
    return [(v, table[v]) for v in variants if v in table]
