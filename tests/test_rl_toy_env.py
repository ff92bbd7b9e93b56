"""A tiny rsl-rl VecEnv (point masses pushed to the origin) to test the runner glue in isolation.

Not a stand-in for MimicEnv: it exists so that checkpoint / resume / SIGINT / DDP behaviour can
be checked in a second without physics (``support.PointEnv``; ``python tests/support.py LOG_DIR
ITERS`` trains on it, the SIGINT test runs that in a subprocess).
"""

from __future__ import annotations

from support import make_runner


def test_toy_env_learns(tmp_path):
    """Sanity of the harness: PPO via HybridRunner raises the toy env's return within 20 iterations."""
    r = make_runner(tmp_path, num_envs=8)
    r.learn(20)
    rew = [h["mean_reward"] for h in r.history]  # fixed 50-step episodes: first complete at it 4
    assert rew[-1] > rew[3] + 2.0, rew


def test_building_the_runner_prints_parameter_counts_not_the_network_reprs(capsys):
    """rsl-rl prints each network's ``nn.Module`` repr while the runner builds it: kept out of
    stdout, one line of parameter counts instead; the rest of what rsl-rl prints meanwhile passes
    (its observation-set block), and ``print_block`` shows the reprs as well."""
    make_runner(None)
    out = capsys.readouterr().out
    for text in ("Actor Model:", "Critic Model:", "MLPModel(", "Linear(in_features", "ELU("):
        assert text not in out, out
    # [16, 16] hidden layers: actor 4 -> 16 -> 16 -> 2 plus 2 action stds, critic 5 -> 16 -> 16 -> 1
    assert out.count("[train] networks: ") == 1
    assert "[train] networks: actor 388 parameters, critic 385 parameters\n" in out, out
    assert "Resolved observation sets" in out
    make_runner(None, print_block=True)
    out = capsys.readouterr().out
    assert "Actor Model: MLPModel(" in out and "Critic Model: MLPModel(" in out
    assert "[train] networks: actor 388 parameters" in out


def test_filtered_stdout_drops_only_the_reprs_and_everything_passes_on_an_error(capsys):
    """A multi-line and a one-line repr are dropped, the lines around them and stderr are kept; an
    error inside the block passes everything on unfiltered."""
    import sys

    import pytest

    from hybridmimic_rl.rl.console import NETWORK_REPRS, filtered_stdout

    block = "Actor Model: MLPModel(\n  (mlp): MLP(\n    (0): Linear()\n  )\n)\nCritic Model: Tiny()\n"
    with filtered_stdout(NETWORK_REPRS):
        print("before")
        print(block, end="")
        print("UserWarning: a real warning", file=sys.stderr)  # warnings and errors: stderr, untouched
        print("after", file=sys.stdout)
    cap = capsys.readouterr()
    assert cap.out == "before\nafter\n" and "a real warning" in cap.err
    with pytest.raises(RuntimeError, match="boom"), filtered_stdout(NETWORK_REPRS):
        print(block, end="")
        raise RuntimeError("boom")
    assert capsys.readouterr().out == block  # on an error nothing is hidden
