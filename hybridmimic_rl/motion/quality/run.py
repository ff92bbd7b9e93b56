"""Which gates a clip gets: :func:`run_gates` (arrays) and :func:`clip_gates` (a clip)."""

from __future__ import annotations

import numpy as np

from .flight import flight_gates, flight_mask, flights
from .gates import (
    gate_alternate,
    gate_duration,
    gate_floor,
    gate_joint_limits,
    gate_joint_speed,
    gate_slip,
    gate_vertical_force,
    gate_zmp,
)
from .glitches import clip_glitches, gate_glitch, glitch_frames
from .kin import GateResult, clip_qpos, kinematics
from .stance import gate_hover, gate_schedule, gate_skate, schedule_masks


def run_gates(
    qpos: np.ndarray, fps: float, contact: np.ndarray, duration: float | None = None, zmp: bool = True,
    alternate: bool = False, speed: bool = False, flight: bool = True,
    schedule: tuple[np.ndarray, np.ndarray] | None = None, force: bool | None = None,
) -> list[GateResult]:
    """All applicable gates of one clip: joint limits, floor, slip, glitch, foot skate and hover
    (on the ``schedule``'s stance frames, else on the contact labels), optionally duration, ZMP,
    the vertical force (``force``; by default with the ZMP: both are the dynamic gates),
    alternation and joint speed, the contact schedule (with a ``schedule``: ``(stance (T,2),
    flight (T,))``) and, if the clip has a flight (in the schedule if it has one, else by the
    labels), the per-frame flight gates."""
    T = qpos.shape[0]
    if contact.shape != (T, 2):
        raise ValueError(f"quality: contact shape {contact.shape}, expected ({T}, 2)")
    kin = kinematics(qpos)
    stance = contact > 0.5 if schedule is None else schedule[0]
    glitches = clip_glitches(qpos, kin, fps)
    out = [gate_joint_limits(qpos), gate_floor(kin), gate_slip(kin, contact), gate_glitch(glitches),
           gate_skate(kin, stance, fps), gate_hover(kin, stance)]
    if duration is not None:
        out.append(gate_duration(T, fps, duration))
    if zmp:
        out.append(gate_zmp(kin, contact, fps))
    if zmp if force is None else force:
        out.append(gate_vertical_force(kin, contact, fps))
    if alternate:
        out.append(gate_alternate(contact))
    if speed:
        out.append(gate_joint_speed(qpos, fps))
    if schedule is not None:
        out.append(gate_schedule(contact, schedule[1], schedule[0]))
    if flight:
        mask = flight_mask(kin, contact) if schedule is None else schedule[1]
        found = flights(kin.com[:, 2], mask, fps, glitch_frames(glitches, T))
        out += flight_gates(found)
    return out


def clip_gates(clip, dynamic: bool = False) -> list[GateResult]:
    """The gates of a retargeted or imported clip (:func:`run_gates`, on its stored contact
    schedule if it has one). ``dynamic=False`` (the retargeter's and importer's gates, which
    decide whether a clip is written): without ZMP, vertical force and joint speed, since a
    kinematic retarget of human motion is not dynamically planned. ``dynamic=True`` (the library report,
    :mod:`.report`, judges every mocap clip so): with the ``zmp`` and ``joint_speed`` gates of
    the built-in clips and ``vertical_force``, same definitions and limits (docs/MOTIONS.md)."""
    sched = schedule_masks(clip.meta, clip.num_frames, clip.fps)
    return run_gates(clip_qpos(clip), clip.fps, clip.contact, zmp=dynamic, speed=dynamic, schedule=sched)
