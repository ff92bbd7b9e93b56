"""The motion command: reference state of each env's clip and phase, re-anchored bodies, and the
construction of a task's motion set on the device (issue 25: one policy, many clips).

* :class:`MotionTensors` holds the clips of a motion set (:mod:`hybridmimic_rl.motion.motion_set`;
  a single clip is the one-clip set) in one flat frame table and returns the reference state of
  every env's clip at its phase (linear interpolation between frames, normalised lerp for
  quaternions), so clips of any length and frame rate play at the 50 Hz policy rate.
* :func:`relative_reference_bodies` is BeyondMimic's re-anchoring of the reference bodies.
* :class:`~hybridmimic_rl.envs.sampling.AdaptiveSampler` (re-exported here) is BeyondMimic's
  failure-weighted start sampling, over (clip, phase bin).
* :func:`motion_command` builds both for an env config: the FCS contact schedule (paper Fig. 4
  caption) of each clip, so the contact states, the reference torque and every Hybrid term follow
  each env's own clip.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import torch

from hybridmimic_rl.math.quat import normalize, quat_apply, quat_conj, quat_mul, yaw_quat
from robots.t1 import constants as C

from .config import MimicEnvCfg
from .sampling import AdaptiveSampler

if TYPE_CHECKING:
    from hybridmimic_rl.motion import MotionClip
    from hybridmimic_rl.motion.motion_set import ClipSet

__all__ = ["AdaptiveSampler", "MotionTensors", "RefState", "motion_command", "relative_reference_bodies"]


@dataclass
class RefState:
    """Reference state of every env at its current phase (world frame, wxyz)."""

    joint_pos: torch.Tensor  # (N, n)
    joint_vel: torch.Tensor  # (N, n)
    body_pos_w: torch.Tensor  # (N, nb, 3)
    body_quat_w: torch.Tensor  # (N, nb, 4)
    body_lin_vel_w: torch.Tensor  # (N, nb, 3)
    body_ang_vel_w: torch.Tensor  # (N, nb, 3)
    contact: torch.Tensor  # (N, 2)


class MotionTensors:
    """The clips of a motion set on the env's device; ``sample(t, clip)`` gives the reference state
    of clip ``clip (N,)`` at times ``t (N,)`` s.

    Storage: one flat ``(sum of the clips' frames, D)`` table (every field of every frame in one
    row; clip ``c`` occupies rows ``offset_c .. offset_c + T_c - 1``), so memory is the sum of the
    clips' frames, not N times the longest; per clip a float ``(fps, duration)`` and an integer
    ``(T - 2, offset)`` row, gathered per env. Each clip plays at its own frame rate: frame
    ``floor(t fps_c)`` of clip ``c`` and the next are interpolated linearly, quaternions by
    normalised lerp along the shorter arc, contact labels from the nearer frame; times are clamped
    to ``[0, duration_c]``. Shapes are fixed and nothing reads the host (a captured step's call).
    A single clip is the one-clip set (``clip`` may then be omitted).
    """

    def __init__(
        self,
        clips: MotionClip | Sequence[MotionClip],
        device: torch.device,
        contact: np.ndarray | Sequence[np.ndarray | None] | None = None,
        names: Sequence[str] | None = None,
    ) -> None:
        """``contact``: per clip ``(T_c, 2)`` labels to ``sample`` (default: each clip's own)."""
        single = not isinstance(clips, (list, tuple))
        clips = [clips] if single else list(clips)
        contacts = [contact] if single else list(contact or [None] * len(clips))
        if not clips or len(contacts) != len(clips):
            raise ValueError(f"MotionTensors: {len(clips)} clips and {len(contacts)} contact tables")
        self.names = tuple(names) if names is not None else tuple(f"clip{i}" for i in range(len(clips)))
        self.num_clips = len(clips)
        tables, labels, self._shapes = [], [], None
        for i, (clip, lab) in enumerate(zip(clips, contacts, strict=True)):
            where = "motion clip" if self.num_clips == 1 else f"motion clip {self.names[i]!r}"
            table, shapes, lab_t = _clip_table(clip, lab, device, where)
            self._shapes = self._shapes or shapes
            tables.append(table)
            labels.append(lab_t)
        T = [int(t.shape[0]) for t in tables]
        self.num_frames_s = tuple(T)
        self.offsets_s = tuple(int(o) for o in np.concatenate([[0], np.cumsum(T)[:-1]]))
        self.fps_s = tuple(float(c.fps) for c in clips)
        self.durations_s = tuple((t - 1) / f for t, f in zip(T, self.fps_s, strict=True))
        self.num_frames = sum(T)
        # one (sum T, D) table: ``sample`` gathers two rows per env and interpolates them in a
        # handful of kernels (it runs twice per env step on all envs); the fields are views into it
        self._frames = torch.cat(tables, dim=0).contiguous()
        self._nquat = int(np.prod(self._shapes["body_quat_w"]))  # the quaternions are the last columns
        for name, x in self._split(self._frames).items():
            setattr(self, name, x)
        self.contact = torch.cat(labels, dim=0)
        f32 = dict(dtype=torch.float32, device=device)
        # per clip: float (fps, duration) and integer (T - 2, offset), gathered per env
        self._clip_f = torch.tensor(list(zip(self.fps_s, self.durations_s, strict=True)), **f32)
        rows = [(t - 2, o) for t, o in zip(T, self.offsets_s, strict=True)]
        self._clip_i = torch.tensor(rows, dtype=torch.long, device=device)
        self.durations = self._clip_f[:, 1]  # (C,) s

    @property
    def duration(self) -> float:
        """The clip's duration (s) of a one-clip set (sets: ``durations_s``, or per env
        ``MimicEnv.clip_duration``)."""
        return self._single("duration", self.durations_s[0])

    @property
    def fps(self) -> float:
        return self._single("fps", self.fps_s[0])

    def _single(self, what: str, value: float) -> float:
        if self.num_clips != 1:
            raise ValueError(f"MotionTensors.{what}: a set of {self.num_clips} clips has one per clip")
        return value

    def _split(self, rows: torch.Tensor) -> dict[str, torch.Tensor]:
        out, c = {}, 0
        for name, shape in self._shapes.items():
            n = int(np.prod(shape))
            out[name] = rows[:, c : c + n].view(rows.shape[0], *shape)
            c += n
        return out

    def sample(self, time_s: torch.Tensor, clip: torch.Tensor | None = None) -> RefState:
        if clip is None:
            self._single("sample without clip indices", 0.0)
            clip = torch.zeros_like(time_s, dtype=torch.long)
        cf, ci = self._clip_f[clip], self._clip_i[clip]
        f = torch.minimum(time_s.clamp_min(0.0), cf[:, 1]) * cf[:, 0]
        i0 = torch.minimum(f.long(), ci[:, 0])  # floor (f >= 0), at most the clip's last-but-one frame
        a = (f - i0).clamp_(0.0, 1.0)[:, None]
        rows = i0 + ci[:, 1]
        x0, x1 = self._frames[rows], self._frames[rows + 1]
        x = torch.lerp(x0, x1, a)  # linear interpolation of every field
        nq = self._nquat
        q0, q1 = x0[:, -nq:].view(-1, nq // 4, 4), x1[:, -nq:].view(-1, nq // 4, 4)
        w = a[:, :, None]
        w1 = torch.copysign(w, (q0 * q1).sum(-1, keepdim=True))  # -w: take the shorter arc
        quat = normalize(q0 * (1.0 - w) + q1 * w1)
        contact = self.contact[rows + (a[:, 0] >= 0.5)]
        parts = self._split(x)
        return RefState(
            joint_pos=parts["joint_pos"],
            joint_vel=parts["joint_vel"],
            body_pos_w=parts["body_pos_w"],
            body_quat_w=quat,
            body_lin_vel_w=parts["body_lin_vel_w"],
            body_ang_vel_w=parts["body_ang_vel_w"],
            contact=contact,
        )


def _clip_table(clip, contact, device, where: str) -> tuple[torch.Tensor, dict, torch.Tensor]:
    """One clip as ``(T, D)`` rows (fields in ``RefState`` order, quaternions last), the field
    shapes, and its ``(T, 2)`` contact labels; errors name the clip (``where``)."""
    names = tuple(clip.joint_names)
    if names != C.JOINT_NAMES:
        missing = sorted(set(C.JOINT_NAMES) - set(names))
        extra = sorted(set(names) - set(C.JOINT_NAMES))
        raise ValueError(
            f"{where} joints do not match the robot (constants.JOINT_NAMES order): "
            f"missing {missing}, unknown {extra}, got order {list(names)}"
        )
    bodies = tuple(clip.body_names)
    if bodies != C.BODY_NAMES:
        raise ValueError(f"{where} bodies {list(bodies)} differ from constants.BODY_NAMES")
    T = int(np.asarray(clip.joint_pos).shape[0])
    if T < 2:
        raise ValueError(f"{where} needs at least 2 frames, got {T}")

    def t(x) -> torch.Tensor:
        return torch.as_tensor(np.asarray(x, dtype=np.float32), device=device)

    fields = {
        "joint_pos": t(clip.joint_pos), "joint_vel": t(clip.joint_vel), "body_pos_w": t(clip.body_pos_w),
        "body_lin_vel_w": t(clip.body_lin_vel_w), "body_ang_vel_w": t(clip.body_ang_vel_w),
        "body_quat_w": t(clip.body_quat_w),
    }  # fmt: skip
    for name, x in fields.items():
        if not bool(torch.isfinite(x).all()):
            raise ValueError(f"{where} field {name} contains non-finite values")
    shapes = {k: tuple(x.shape[1:]) for k, x in fields.items()}
    table = torch.cat([x.reshape(T, -1) for x in fields.values()], dim=1)
    labels = t(clip.contact if contact is None else contact)
    if tuple(labels.shape) != (T, 2):
        raise ValueError(f"{where} contact labels must have shape ({T}, 2), got {tuple(labels.shape)}")
    return table, shapes, labels


def relative_reference_bodies(
    ref_pos: torch.Tensor, ref_quat: torch.Tensor, anchor_pos: torch.Tensor, anchor_quat: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """BeyondMimic's re-anchored reference bodies.

    The reference is moved so that its anchor (body 0) sits on the robot's anchor in x-y (keeping
    the reference height) and turned by the heading difference ``yaw(q_robot q_ref^-1)``.
    ``ref_pos (N, nb, 3)``, ``ref_quat (N, nb, 4)``, ``anchor_pos (N, 3)``, ``anchor_quat (N, 4)``.
    """
    nb = ref_pos.shape[1]
    delta_pos = anchor_pos.clone()
    delta_pos[:, 2] = ref_pos[:, 0, 2]
    delta_q = yaw_quat(quat_mul(anchor_quat, quat_conj(ref_quat[:, 0])))
    dq = delta_q[:, None].expand(-1, nb, -1)
    pos = delta_pos[:, None] + quat_apply(dq, ref_pos - ref_pos[:, :1])
    quat = quat_mul(dq, ref_quat)
    return pos, quat


def motion_command(
    clips: ClipSet, cfg: MimicEnvCfg, device: torch.device, gen: torch.Generator
) -> tuple[MotionTensors, AdaptiveSampler]:
    """The reference tensors and start sampler of a loaded motion set for an env config. FCS
    variants sample each clip's fixed contact schedule (reference foot height, paper Fig. 4
    caption) instead of its own labels."""
    schedules: list[np.ndarray | None] = [None] * len(clips.clips)
    if cfg.uses_fcs:
        from hybridmimic_rl.motion.clip import contact_schedule

        cc = cfg.controller
        schedules = [contact_schedule(c, cc.fcs_contact_height, cc.fcs_contact_speed) for c in clips.clips]
    motion = MotionTensors(list(clips.clips), device, schedules, clips.names)
    sampler = AdaptiveSampler(motion.durations_s, cfg.command, device, gen, clips.weights)
    return motion, sampler
