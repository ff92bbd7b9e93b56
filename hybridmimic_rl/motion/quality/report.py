"""The gate report of a folder of clips (the library: ``data/motions``): per clip its duration, foot
skate and hover on its stance frames, the CoM's vertical acceleration in its flights (frame by
frame), its joint-limit margin, its ZMP margin, smallest vertical force and peak joint speed, and
which gates fail. Every
clip is judged for ZMP and joint speed: the built-ins by their own gate set, the others (mocap,
imported) by :func:`.run.clip_gates` with ``dynamic=True``. The command line is :mod:`.__main__`."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .flight import flight_mask, flights
from .gates import joint_limit_margin
from .kin import GateResult, clip_qpos, kinematics
from .run import clip_gates, run_gates
from .stance import schedule_masks, skate_speeds

BUILTIN_MAKER = "scripts/make_motions.py"


@dataclass(frozen=True)
class ClipRow:
    """One clip's line of the report."""

    name: str
    kind: str  # "built-in" | "mocap" | "other"
    seconds: float
    skate_median: float  # m/s over the stance frames
    skate_max: float
    hover_max: float  # m
    flight_frames: int  # judged flight frames (interior)
    flight_median: float  # m/s^2, NaN without flight
    flight_min: float
    flight_max: float
    margin: float  # rad, smallest distance of a hinge to its range end
    margin_joint: str
    gates: tuple[GateResult, ...]

    @property
    def failed(self) -> list[GateResult]:
        return [g for g in self.gates if not g.passed]

    def gate(self, name: str) -> GateResult | None:
        return next((g for g in self.gates if g.name == name), None)


def clip_row(name: str, clip) -> ClipRow:
    """Measure one clip (:class:`ClipRow`); built-in clips (made by ``make_motions.py``) get their
    own gates (duration, ZMP, vertical force, joint speed too), the others :func:`.run.clip_gates`
    with the ZMP, vertical-force and joint-speed gates (``dynamic=True``)."""
    from hybridmimic_rl.motion.library import BUILTIN_DURATIONS

    q = clip_qpos(clip)
    kin = kinematics(q)
    sched = schedule_masks(clip.meta, clip.num_frames, clip.fps)
    stance, flight = (clip.contact > 0.5, flight_mask(kin, clip.contact)) if sched is None else sched
    builtin = clip.meta.get("made_by") == BUILTIN_MAKER and name in BUILTIN_DURATIONS
    if builtin:
        gates = run_gates(q, clip.fps, clip.contact, duration=BUILTIN_DURATIONS[name], speed=True,
                          schedule=sched)
    else:
        gates = clip_gates(clip, dynamic=True)
    v = skate_speeds(kin, stance, clip.fps)
    low = np.where(stance, kin.foot_low(), -np.inf)
    acc = [f.acc for f in flights(kin.com[:, 2], flight, clip.fps) if f.acc.size]
    acc = np.concatenate(acc) if acc else np.zeros(0)
    margin, joint, _ = joint_limit_margin(q)
    kind = "built-in" if builtin else ("mocap" if clip.meta.get("generator") == "retarget" else "other")
    nan = float("nan")
    return ClipRow(
        name, kind, clip.num_frames / clip.fps,
        float(np.nanmedian(v)) if np.isfinite(v).any() else 0.0,
        float(np.nanmax(v)) if np.isfinite(v).any() else 0.0,
        max(0.0, float(low.max())) if stance.any() else 0.0,
        int(acc.size), float(np.median(acc)) if acc.size else nan,
        float(acc.min()) if acc.size else nan, float(acc.max()) if acc.size else nan,
        margin, joint, tuple(gates),
    )


def library_files(folder: Path) -> list[Path]:
    """Every ``*.npz`` in ``folder`` (first, by name) and then in its sub-folders (by path)."""
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: not a folder of clips")
    files = sorted(folder.rglob("*.npz"), key=lambda p: (p.parent != folder, str(p)))
    if not files:
        raise FileNotFoundError(f"{folder}: no .npz clips in this folder or below it")
    return files


def report_rows(folder: Path) -> list[ClipRow]:
    """:func:`clip_row` of every clip of :func:`library_files` (loaded at their stored rate)."""
    from hybridmimic_rl.motion.library import load_motion

    return [clip_row(p.stem, load_motion(p, fps_out=None)) for p in library_files(folder)]


HEAD = ("| clip | kind | s | skate median / max mm/s | hover max mm | flight a_z m/s^2: median "
        "(min .. max, frames) | joint-limit margin rad | ZMP margin mm | min vertical force weight | "
        "joint speed x limit | gates |\n|---|---|---|---|---|---|---|---|---|---|---|")


def joint_of(g: GateResult) -> str:
    """The joint named in a ``joint_speed`` gate's detail (``x limit (Left_Knee_Pitch, frame 54)``)."""
    m = re.search(r"\((\w+), frame", g.detail)
    return m.group(1) if m else "?"


def markdown(rows: list[ClipRow]) -> str:
    """The report as a markdown table (:data:`HEAD`); failed gates are named with value and limit."""
    lines = [HEAD]
    for r in rows:
        fl = "-" if not r.flight_frames else (
            f"{r.flight_median:.2f} ({r.flight_min:.2f} .. {r.flight_max:.2f}, {r.flight_frames})")
        failed = "FAIL " + "; ".join(g.missed() for g in r.failed)
        gates = f"all {len(r.gates)} pass" if not r.failed else failed
        zmp, force, speed = r.gate("zmp"), r.gate("vertical_force"), r.gate("joint_speed")
        zmp_s = "-" if zmp is None else f"{1000 * zmp.value:.0f}"
        force_s = "-" if force is None else f"{force.value:+.3f}"
        speed_s = "-" if speed is None else f"{speed.value:.3f} ({joint_of(speed)})"
        lines.append(f"| `{r.name}` | {r.kind} | {r.seconds:.2f} | {1000 * r.skate_median:.1f} / "
                     f"{1000 * r.skate_max:.1f} | {1000 * r.hover_max:.1f} | {fl} | {max(r.margin, 0.0):.3f} "
                     f"({r.margin_joint}) | {zmp_s} | {force_s} | {speed_s} | {gates} |")
    return "\n".join(lines)
