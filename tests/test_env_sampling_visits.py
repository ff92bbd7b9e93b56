"""The adaptive start sampler under a hazard that is the same at every phase (an independent toy
process, no physics): BeyondMimic's failure counts pile the starts up at the clip's end; the
per-visit weighting (``adaptive_per_visit``) keeps them uniform, as the hazard is."""

from __future__ import annotations

import dataclasses

import torch

from hybridmimic_rl.envs.config import CommandCfg
from hybridmimic_rl.envs.sampling import AdaptiveSampler

DURATION, DT = 10.0, 0.02  # a 10 s clip in 10 one-second bins, 50 policy steps per bin
HAZARD = 0.002  # failures per env step, at every phase (the trained jump's ~2 per 1000)


def settle(per_visit: bool, steps: int = 12000, envs: int = 2048) -> AdaptiveSampler:
    """Run the toy process: each env steps through the clip, fails with probability HAZARD per
    step, and starts again from the sampler when it fails or reaches the clip's end (the env's
    time-out), the sampler updated every step with all envs' phases and the failures."""
    cfg = dataclasses.replace(CommandCfg(), adaptive_per_visit=per_visit, adaptive_alpha=0.002)
    gen = torch.Generator().manual_seed(0)
    s = AdaptiveSampler(DURATION, cfg, torch.device("cpu"), gen)
    phase = torch.rand(envs, generator=gen) * DURATION
    for _ in range(steps):
        phase += DT
        failed = torch.rand(envs, generator=gen) < HAZARD
        s.update(phase, failed)
        done = failed | (phase + 0.5 * DT > DURATION)
        phase = torch.where(done, s.sample(envs), phase)
    return s


def test_failure_counts_pile_the_starts_up_at_the_end_and_per_visit_weights_do_not():
    raw = settle(per_visit=False).probabilities()
    # BeyondMimic's counts: most starts in the last two bins though the hazard is flat
    assert raw[-2:].sum() > 0.55 and raw[:5].sum() < 0.1, raw
    visit = settle(per_visit=True).probabilities()
    # per visit: within sampling noise of uniform (0.1 per bin)
    assert torch.all((visit - 0.1).abs() < 0.03), visit


def test_per_visit_state_round_trips_and_old_states_load():
    s = settle(per_visit=True, steps=300, envs=256)
    state = s.state_dict()
    assert state["visit_count"].shape == (10,) and bool((state["visit_count"] > 0).all())
    cfg = dataclasses.replace(CommandCfg(), adaptive_per_visit=True, adaptive_alpha=0.002)
    t = AdaptiveSampler(DURATION, cfg, torch.device("cpu"), torch.Generator().manual_seed(1))
    t.load_state_dict(state)
    torch.testing.assert_close(t.probabilities(), s.probabilities(), rtol=0, atol=0)
    old = {k: v for k, v in state.items() if k != "visit_count"}  # a checkpoint of before
    u = AdaptiveSampler(DURATION, cfg, torch.device("cpu"), torch.Generator().manual_seed(1))
    u.load_state_dict(old)
    assert torch.equal(u.failed_count, s.failed_count) and bool((u.visit_count == 0).all())
