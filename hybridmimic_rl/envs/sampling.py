"""Adaptive start sampling over (clip, phase bin): BeyondMimic's scheme extended to a motion set.

BeyondMimic (Liao et al. 2025) cuts its one clip into bins of ``bin_s`` (1 s); every failed
episode adds to the bin where it failed, the counts are an exponential moving average with rate
``alpha``, and a start bin is drawn with probability ``smoothed count + uniform_ratio / n_bins``
(normalised), the smoothing kernel ``lambda^k`` (``k < kernel_size``) looking *forward*, so a
failure in bin ``b`` also raises the bins just before it.

For a set of clips with weights ``w_c`` (normalised), every clip is cut into its own
``n_c = ceil(duration_c / bin_s)`` bins and all bins are laid end to end (``B = sum n_c`` "flat"
bins). A failure adds to the flat bin of its clip and phase, and a flat bin ``(c, j)`` is drawn
with probability proportional to

    smoothed failure count (c, j) + uniform_ratio * w_c / n_c,

the kernel not reaching past the end of its clip (the clip's last bin is repeated, as
BeyondMimic pads its one clip). Without failures an episode starts on clip ``c`` with
probability ``w_c``, uniformly in its phase; a clip whose episodes fail gathers failure mass and
is drawn more often, in proportion to how much it fails (as a bin is within a clip). A one-clip
set is BeyondMimic's sampler exactly (same draws, same numbers).

**Per-visit weighting (ours, ``adaptive_per_visit``, off by default).** A failure count is not
a failure rate: an episode runs from its start to the clip's end, so a late bin is visited by
every episode that started before it, and with a uniform hazard per step the counts grow towards
the end; the starts follow the counts, the late bins get even more visits, and the sampler
settles with most starts in the clip's last seconds (a uniform hazard of 0.002 per step on a
10 s clip of 10 bins: 41 % of the starts in the last bin, 65 % in the last two, 7 % in the first
five; ``tests/test_env_sampling_visits.py``). The trained jump's and walk's samplers look the same
(docs/RESULTS.md). With ``adaptive_per_visit`` the env also counts each bin's env-steps (an EMA
with the same ``alpha``) and a bin's weight is its failures per visit, normalised over the bins
and mixed with the uniform floor: ``(1 - u) r_b / sum(r) + u w_c / n_c`` (``u`` the uniform
ratio); a uniform hazard then gives uniform starts.

Fixed shapes and no host reads: the bin is drawn by inverting the CDF (``searchsorted``; no
``multinomial`` checks), the failure counts are updated in place with a masked ``index_add_`` (a
captured CUDA-graph step keeps reading the same buffers); per-clip quantities are gathers from
small per-bin / per-clip tables built once.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from .config import CommandCfg


class AdaptiveSampler:
    """Start (clip, phase) sampling of a motion set; ``durations`` (s) per clip (a number: one clip),
    ``weights`` their relative sampling weights (default equal)."""

    def __init__(
        self,
        durations: float | Sequence[float],
        cfg: CommandCfg,
        device: torch.device,
        generator: torch.Generator,
        weights: Sequence[float] | None = None,
    ) -> None:
        durs = [float(durations)] if isinstance(durations, (int, float)) else [float(d) for d in durations]
        C = len(durs)
        w = np.ones(C) if weights is None else np.asarray(weights, dtype=np.float64)
        if C == 0 or w.shape != (C,) or not (np.isfinite(w).all() and (w > 0).all()):
            raise ValueError(f"AdaptiveSampler: need one weight > 0 per clip, got {list(w)} for {C} clips")
        w = w / w.sum()
        self.cfg, self.device, self.gen = cfg, device, generator
        self.num_clips, self.durations, self.weights = C, tuple(durs), tuple(float(x) for x in w)
        nb = np.array([max(1, int(np.ceil(d / cfg.bin_s))) for d in durs])
        start = np.concatenate([[0], np.cumsum(nb)[:-1]])
        self.clip_bins = tuple(int(n) for n in nb)
        self.num_bins = int(nb.sum())
        self.failed_count = torch.zeros(self.num_bins, device=device)
        self.visit_count = torch.zeros(self.num_bins, device=device)  # EMA of env-steps per bin
        k = [cfg.adaptive_lambda**i for i in range(cfg.adaptive_kernel_size)]
        self.kernel = [v / sum(k) for v in k]  # python floats: no device reads per step
        clip_of = np.repeat(np.arange(C), nb)  # flat bin -> clip
        local = np.concatenate([np.arange(n) for n in nb])  # flat bin -> bin within its clip
        dur = np.asarray(durs)
        f32 = dict(dtype=torch.float32, device=device)
        # per flat bin: (bin within the clip, bins of the clip, clip duration); its clip
        self._bin_f = torch.tensor(np.stack([local, nb[clip_of], dur[clip_of]], -1), **f32)
        self._bin_clip = torch.tensor(clip_of, dtype=torch.long, device=device)
        # per clip: (duration >= 1e-9, bins) and (last bin, first flat bin)
        self._clip_f = torch.tensor(np.stack([np.maximum(dur, 1e-9), nb], -1), **f32)
        self._clip_i = torch.tensor(np.stack([nb - 1, start], -1), dtype=torch.long, device=device)
        self._floor = torch.tensor(cfg.adaptive_uniform_ratio * w[clip_of] / nb[clip_of], **f32)
        last = start[clip_of] + nb[clip_of] - 1
        self._taps = [torch.tensor(np.minimum(np.arange(self.num_bins) + j, last), device=device)
                      for j in range(len(self.kernel))]  # fmt: skip
        self._weight_cdf = torch.tensor(np.cumsum(w), **f32)
        self._dur = torch.tensor(dur, **f32)  # (C,) s
        self._member = torch.tensor((clip_of[None] == np.arange(C)[:, None]).astype(np.float32), **f32)

    @property
    def duration(self) -> float:
        """The clip's duration (s) of a one-clip sampler."""
        if self.num_clips != 1:
            raise ValueError(f"AdaptiveSampler.duration: a set of {self.num_clips} clips has one per clip")
        return self.durations[0]

    def _clips(self, clip: torch.Tensor | None, like: torch.Tensor) -> torch.Tensor:
        if clip is not None:
            return clip
        if self.num_clips != 1:
            raise ValueError(f"AdaptiveSampler: a set of {self.num_clips} clips needs the clip of each time")
        return torch.zeros_like(like, dtype=torch.long)

    def bin_of(self, time_s: torch.Tensor, clip: torch.Tensor | None = None) -> torch.Tensor:
        """Flat bin of each (clip, phase)."""
        c = self._clips(clip, time_s)
        cf, ci = self._clip_f[c], self._clip_i[c]
        b = (time_s / cf[:, 0] * cf[:, 1]).long().clamp_min(0)
        return torch.minimum(b, ci[:, 0]) + ci[:, 1]

    def update(
        self, failed_time_s: torch.Tensor, mask: torch.Tensor | None = None, clip: torch.Tensor | None = None
    ) -> None:
        """EMA update with the phases (and clips) at which episodes failed: ``failed_time_s (k,)``
        seconds, or the phases of all envs with ``mask (k,)`` selecting the failed ones (fixed
        shape, no sync); ``clip (k,)`` their clips (None: a one-clip set). ``failed_count`` is
        updated in place (a captured env step keeps reading the same buffer)."""
        current = torch.zeros(self.num_bins, device=self.device)
        bins = self.bin_of(failed_time_s, clip) if failed_time_s.numel() else None
        if bins is not None:
            weight = torch.ones_like(failed_time_s) if mask is None else mask.to(failed_time_s.dtype)
            current.index_add_(0, bins, weight)
        a = self.cfg.adaptive_alpha
        self.failed_count.mul_(1.0 - a).add_(current, alpha=a)
        if self.cfg.adaptive_per_visit and mask is not None:  # all envs' phases: this step's visits
            visits = torch.zeros(self.num_bins, device=self.device)
            if bins is not None:
                visits.index_add_(0, bins, torch.ones_like(failed_time_s))
            self.visit_count.mul_(1.0 - a).add_(visits, alpha=a)

    def probabilities(self) -> torch.Tensor:
        """``(B,)`` probability of each flat bin: (smoothed failure count + uniform_ratio w_c / n_c),
        normalised; the smoothing is a sum of gathered, forward-shifted copies (elementwise ops
        only: no cuDNN in a captured step)."""
        if self.cfg.adaptive_per_visit:
            rate = self.failed_count / self.visit_count.clamp_min(1e-6)
            u = self.cfg.adaptive_uniform_ratio
            total = rate.sum()
            p = (1.0 - u) * rate / total.clamp_min(1e-12) + self._floor
            p = torch.where(total > 0, p, self._floor)
        else:
            p = self.failed_count + self._floor
        if len(self.kernel) > 1:
            p = sum(w * p[tap] for tap, w in zip(self._taps, self.kernel, strict=True))
        return p / p.sum()

    def clip_probabilities(self) -> torch.Tensor:
        """``(C,)`` probability that an episode starts on each clip."""
        return self._member @ self.probabilities()

    def clip_failures(self) -> torch.Tensor:
        """``(C,)`` EMA failure count of each clip (the sum over its bins)."""
        return self._member @ self.failed_count

    def draw(self, k: int) -> tuple[torch.Tensor, torch.Tensor]:
        """``k`` starts ``(clip (k,) long, phase (k,) s)``: with ``fixed_start_phase`` that phase
        (clamped to the clip; clip by weight), else a flat bin from :meth:`probabilities` (uniform
        inside it) or, ``adaptive`` off, a clip by weight at a uniform phase."""
        cfg, dev, gen = self.cfg, self.device, self.gen
        if cfg.fixed_start_phase is not None:
            t = torch.full((k,), float(cfg.fixed_start_phase), device=dev)
            if self.num_clips == 1:
                return torch.zeros(k, dtype=torch.long, device=dev), t.clamp(0.0, self.durations[0])
            c = self._by_weight(torch.rand(k, device=dev, generator=gen))
            return c, torch.minimum(t.clamp_min(0.0), self._dur[c])
        if not cfg.adaptive:
            if self.num_clips == 1:
                t = torch.rand(k, device=dev, generator=gen) * self.durations[0]
                return torch.zeros(k, dtype=torch.long, device=dev), t
            u = torch.rand(2, k, device=dev, generator=gen)
            c = self._by_weight(u[0])
            return c, u[1] * self._dur[c]
        cdf = torch.cumsum(self.probabilities(), 0)
        u = torch.rand(2, k, device=dev, generator=gen)
        b = torch.searchsorted(cdf, u[0] * cdf[-1], right=True).clamp_(max=self.num_bins - 1)
        bf = self._bin_f[b]
        t = (bf[:, 0] + u[1]) / bf[:, 1] * bf[:, 2]
        return self._bin_clip[b], torch.minimum(t.clamp_min(0.0), bf[:, 2])

    def _by_weight(self, u: torch.Tensor) -> torch.Tensor:
        cdf = self._weight_cdf
        return torch.searchsorted(cdf, u * cdf[-1], right=True).clamp_(max=self.num_clips - 1)

    def sample(self, k: int) -> torch.Tensor:
        """``k`` start phases (s) of :meth:`draw` (their clips dropped)."""
        return self.draw(k)[1]

    def entropy(self) -> torch.Tensor:
        """Normalised entropy of the flat-bin distribution (1 = uniform), for logging."""
        p = self.probabilities()
        h = -(p * torch.log(p.clamp_min(1e-12))).sum()
        B = self.num_bins
        return h / max(np.log(B), 1e-12) if B > 1 else torch.ones((), device=self.device)

    def state_dict(self) -> dict[str, torch.Tensor]:
        """The failure statistics a resumed run needs to start episodes as the saved run did
        (checkpoints keep it: without it a resumed run samples uniformly until the counts build
        up again, a visible transient in every chunk); ``clip_bins`` identifies the bin layout."""
        return {"failed_count": self.failed_count.detach().cpu().clone(),
                "visit_count": self.visit_count.detach().cpu().clone(),
                "clip_bins": torch.tensor(self.clip_bins, dtype=torch.long)}  # fmt: skip

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        """Copy saved failure counts into the persistent buffer (in place: a captured step keeps
        reading it); ValueError when they are of another bin layout (another clip or set)."""
        bins = tuple(int(b) for b in state["clip_bins"].tolist())
        if bins != self.clip_bins:
            here = list(self.clip_bins)
            raise ValueError(f"saved start-phase bins {list(bins)} per clip, this env has {here}")
        self.failed_count.copy_(state["failed_count"].to(self.failed_count))
        if "visit_count" in state:  # checkpoints before session 10 have none: it builds up again
            self.visit_count.copy_(state["visit_count"].to(self.visit_count))
