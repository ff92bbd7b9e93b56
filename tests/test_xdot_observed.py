"""``scripts/xdot_pg_signal.observed_slopes``: the correlations of the visited states (the trunk's
velocity beyond the reference's against the coming return and falls), checked against hand-made
rollouts whose returns, fall indicators and least-squares slopes are worked out here
independently (numpy's ``polyfit`` on the flattened valid steps)."""

from __future__ import annotations

import numpy as np
import torch

from scripts.xdot_pg_signal import observed_slopes


def test_one_step_horizon_is_the_plain_regression():  # inputs are float32: slopes to 1e-6
    g = torch.Generator().manual_seed(0)
    T, N = 40, 6
    v = torch.randn(T, N, generator=g)
    r = 2.0 * v + 0.1 * torch.randn(T, N, generator=g)
    falls = v > 1.0
    valid = torch.ones(T, N, dtype=torch.bool)
    out = observed_slopes(v, r, falls, falls, valid, gamma=0.9, h=1)
    x = v.double().numpy().ravel()
    assert abs(out["return"]["slope"] - np.polyfit(x, r.double().numpy().ravel(), 1)[0]) < 1e-6
    assert abs(out["fall"]["slope"] - np.polyfit(x, falls.double().numpy().ravel(), 1)[0]) < 1e-6
    assert abs(out["fall_rate"] - float(falls.double().mean())) < 1e-6


def test_returns_stop_at_the_episode_end_and_falls_look_ahead():
    # one env, 6 steps; an episode ends (a fall) at step 2, a time-out ends one at step 5
    r = torch.tensor([[1.0], [1.0], [1.0], [1.0], [1.0], [1.0]])
    dones = torch.tensor([[False], [False], [True], [False], [False], [True]])
    falls = torch.tensor([[False], [False], [True], [False], [False], [False]])
    gamma, h = 0.5, 3
    # by hand: G_t = sum_{k<h} gamma^k r_{t+k}, cut after the first episode end (its own reward
    # counts); fall_t = 1 if a fall comes within h steps before any other episode end
    G = np.array([1 + 0.5 + 0.25, 1 + 0.5, 1, 1 + 0.5 + 0.25, 1 + 0.5, 1])
    fall = np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0])
    v = torch.tensor([[0.3], [0.1], [-0.2], [0.5], [-0.4], [0.0]])
    valid = torch.ones(6, 1, dtype=torch.bool)
    valid[5] = False  # the last step's look-ahead is cut by the rollout's end: left out
    out = observed_slopes(v, r, dones, falls, valid, gamma, h)
    x, m = v.double().numpy().ravel(), valid.numpy().ravel()
    assert abs(out["return"]["slope"] - np.polyfit(x[m], G[m], 1)[0]) < 1e-6
    assert abs(out["fall"]["slope"] - np.polyfit(x[m], fall[m], 1)[0]) < 1e-6
    assert abs(out["fall_rate"] - fall[m].mean()) < 1e-6
    assert abs(out["v_dev_std"] - np.std(x[m], ddof=1)) < 1e-6
