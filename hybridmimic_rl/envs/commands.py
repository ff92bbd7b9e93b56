"""The motion command: reference state at a clip phase, re-anchored bodies, adaptive start sampling.

* :class:`MotionTensors` holds a :class:`~hybridmimic_rl.motion.MotionClip` as torch tensors and
  returns the reference state at arbitrary times (linear interpolation between frames,
  normalised-lerp for quaternions), so clips of any frame rate play at the 50 Hz policy rate.
* :func:`relative_reference_bodies` is BeyondMimic's re-anchoring of the reference bodies.
* :class:`AdaptiveSampler` is BeyondMimic's failure-weighted start-phase sampling: the clip is cut
  into bins (1 s each); each failed episode adds to the bin where it failed; a start bin is drawn
  with probability ``(smoothed failure rate + uniform_ratio / n_bins)`` (normalised), the smoothing
  kernel ``lambda^k`` looking *forward* so a failure at bin ``b`` raises the bins just before it;
  failure counts are an exponential moving average with rate ``alpha``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from hybridmimic_rl.math.quat import normalize, quat_apply, quat_conj, quat_mul, yaw_quat
from robots.t1 import constants as C

from .config import CommandCfg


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
    """A clip on the env's device; ``sample(t)`` gives the reference state at times ``t (N,)`` s."""

    def __init__(self, clip, device: torch.device, contact: np.ndarray | None = None) -> None:
        """``contact (T, 2)``: the contact labels ``sample`` returns (default: the clip's own)."""
        names = tuple(clip.joint_names)
        if names != C.JOINT_NAMES:
            missing = sorted(set(C.JOINT_NAMES) - set(names))
            extra = sorted(set(names) - set(C.JOINT_NAMES))
            raise ValueError(
                f"motion clip joints do not match the robot (constants.JOINT_NAMES order): "
                f"missing {missing}, unknown {extra}, got order {list(names)}"
            )
        bodies = tuple(clip.body_names)
        if bodies != C.BODY_NAMES:
            raise ValueError(f"motion clip bodies {list(bodies)} differ from constants.BODY_NAMES")
        T = int(np.asarray(clip.joint_pos).shape[0])
        if T < 2:
            raise ValueError(f"motion clip needs at least 2 frames, got {T}")

        def t(x) -> torch.Tensor:
            return torch.as_tensor(np.asarray(x, dtype=np.float32), device=device)

        self.fps = float(clip.fps)
        self.num_frames = T
        self.duration = (T - 1) / self.fps
        fields = {
            "joint_pos": t(clip.joint_pos), "joint_vel": t(clip.joint_vel), "body_pos_w": t(clip.body_pos_w),
            "body_lin_vel_w": t(clip.body_lin_vel_w), "body_ang_vel_w": t(clip.body_ang_vel_w),
            "body_quat_w": t(clip.body_quat_w),
        }  # fmt: skip
        for name, x in fields.items():
            if not bool(torch.isfinite(x).all()):
                raise ValueError(f"motion clip field {name} contains non-finite values")
        # One (T, D) table: ``sample`` gathers two rows per env and interpolates them in a handful of
        # kernels (it runs twice per env step on all envs); the fields are views into it.
        self._shapes = {k: tuple(x.shape[1:]) for k, x in fields.items()}
        self._frames = torch.cat([x.reshape(T, -1) for x in fields.values()], dim=1).contiguous()
        self._nquat = int(np.prod(self._shapes["body_quat_w"]))  # the quaternions are the last columns
        for name, x in self._split(self._frames).items():
            setattr(self, name, x)
        self.contact = t(clip.contact if contact is None else contact)
        if tuple(self.contact.shape) != (T, 2):
            shape = tuple(self.contact.shape)
            raise ValueError(f"motion contact labels must have shape ({T}, 2), got {shape}")

    def _split(self, rows: torch.Tensor) -> dict[str, torch.Tensor]:
        out, c = {}, 0
        for name, shape in self._shapes.items():
            n = int(np.prod(shape))
            out[name] = rows[:, c : c + n].view(rows.shape[0], *shape)
            c += n
        return out

    def sample(self, time_s: torch.Tensor) -> RefState:
        f = time_s.clamp(0.0, self.duration) * self.fps
        i0 = f.long().clamp_(max=self.num_frames - 2)  # floor (f >= 0)
        a = (f - i0).clamp_(0.0, 1.0)[:, None]
        x0, x1 = self._frames[i0], self._frames[i0 + 1]
        x = torch.lerp(x0, x1, a)  # linear interpolation of every field
        nq = self._nquat
        q0, q1 = x0[:, -nq:].view(-1, nq // 4, 4), x1[:, -nq:].view(-1, nq // 4, 4)
        w = a[:, :, None]
        w1 = torch.copysign(w, (q0 * q1).sum(-1, keepdim=True))  # -w: take the shorter arc
        quat = normalize(q0 * (1.0 - w) + q1 * w1)
        contact = self.contact[i0 + (a[:, 0] >= 0.5)]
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


class AdaptiveSampler:
    """BeyondMimic's adaptive start-phase sampling over bins of the clip (see module docstring)."""

    def __init__(
        self, duration: float, cfg: CommandCfg, device: torch.device, generator: torch.Generator
    ) -> None:
        self.cfg = cfg
        self.duration = duration
        self.num_bins = max(1, int(np.ceil(duration / cfg.bin_s)))
        self.device = device
        self.gen = generator
        self.failed_count = torch.zeros(self.num_bins, device=device)
        k = [cfg.adaptive_lambda**i for i in range(cfg.adaptive_kernel_size)]
        self.kernel = [v / sum(k) for v in k]  # python floats: no device reads per step

    def bin_of(self, time_s: torch.Tensor) -> torch.Tensor:
        b = (time_s / max(self.duration, 1e-9) * self.num_bins).long()
        return b.clamp(0, self.num_bins - 1)

    def update(self, failed_time_s: torch.Tensor, mask: torch.Tensor | None = None) -> None:
        """EMA update with the phases at which episodes failed: ``failed_time_s (k,)`` seconds, or
        the phases of all envs with ``mask (k,)`` selecting the failed ones (fixed shape, no sync).
        ``failed_count`` is updated in place (a captured env step keeps reading the same buffer)."""
        current = torch.zeros(self.num_bins, device=self.device)
        if failed_time_s.numel():
            weight = torch.ones_like(failed_time_s) if mask is None else mask.to(failed_time_s.dtype)
            current.index_add_(0, self.bin_of(failed_time_s), weight)
        a = self.cfg.adaptive_alpha
        self.failed_count.mul_(1.0 - a).add_(current, alpha=a)

    def probabilities(self) -> torch.Tensor:
        """``(smoothed failure count + uniform_ratio / n_bins)`` normalised; the smoothing is the
        forward-looking kernel ``lambda^k`` (k < kernel_size) with the last bin replicated past the
        end, written as a sum of shifted copies (elementwise ops only: no cuDNN in a captured step)."""
        p = self.failed_count + self.cfg.adaptive_uniform_ratio / self.num_bins
        K = len(self.kernel)
        if K > 1:
            padded = torch.cat([p, p[-1:].expand(K - 1)])
            p = sum(w * padded[k : k + self.num_bins] for k, w in enumerate(self.kernel))
        return p / p.sum()

    def sample(self, k: int) -> torch.Tensor:
        """``k`` start times (s): a bin drawn from :meth:`probabilities` by inverting its CDF
        (``searchsorted``: no host sync, unlike ``multinomial``'s checks), uniform inside it."""
        if not self.cfg.adaptive:
            return torch.rand(k, device=self.device, generator=self.gen) * self.duration
        cdf = torch.cumsum(self.probabilities(), 0)
        u = torch.rand(2, k, device=self.device, generator=self.gen)
        bins = torch.searchsorted(cdf, u[0] * cdf[-1], right=True).clamp_(max=self.num_bins - 1)
        return ((bins.float() + u[1]) / self.num_bins * self.duration).clamp(0.0, self.duration)

    def entropy(self) -> torch.Tensor:
        """Normalised entropy of the sampling distribution (1 = uniform), for logging."""
        p = self.probabilities()
        h = -(p * torch.log(p.clamp_min(1e-12))).sum()
        return (
            h / max(np.log(self.num_bins), 1e-12) if self.num_bins > 1 else torch.ones((), device=self.device)
        )
