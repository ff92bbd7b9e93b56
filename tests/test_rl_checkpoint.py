"""Checkpoint glue on the toy env: resume state, Ctrl-C, corrupt / foreign checkpoints."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from support import make_runner

from hybridmimic_rl.rl.checkpoint import CheckpointError, check_compatible, load_checkpoint

HERE = Path(__file__).resolve().parent


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    d = tmp_path_factory.mktemp("run")
    r = make_runner(d)
    r.learn(3)
    return r, d / "model_3.pt"


def test_checkpoint_is_weights_only_and_carries_metadata(trained):
    r, path = trained
    assert path.is_file() and not list(path.parent.glob("*.tmp"))
    raw = torch.load(path, weights_only=True)  # no pickled objects
    assert raw["iter"] == 3
    assert raw["infos"]["task_id"] == "Toy-Point-Hybrid" and raw["infos"]["variant"] == "hybrid"
    assert raw["infos"]["agent_cfg"]["algorithm"]["learning_rate"] == 1e-3
    assert raw["infos"]["env_cfg"] == {"name": "point", "num_envs": 4}


def test_resume_restores_iteration_lr_optimizer_and_normaliser(trained, tmp_path):
    r1, path = trained
    r2 = make_runner(tmp_path, seed=1)
    r2.load(str(path))
    assert r2.current_learning_iteration == 3
    assert r2.alg.learning_rate == r1.alg.learning_rate
    assert r2.alg.optimizer.param_groups[0]["lr"] == r1.alg.optimizer.param_groups[0]["lr"]
    n1, n2 = r1.alg.actor.obs_normalizer, r2.alg.actor.obs_normalizer
    assert int(n2.count) == int(n1.count) > 0
    torch.testing.assert_close(n2._mean, n1._mean, rtol=0, atol=0)
    torch.testing.assert_close(n2._var, n1._var, rtol=0, atol=0)
    torch.testing.assert_close(r2.alg.critic.obs_normalizer._mean, r1.alg.critic.obs_normalizer._mean)
    s1, s2 = r1.alg.optimizer.state_dict()["state"], r2.alg.optimizer.state_dict()["state"]
    for k in s1:
        torch.testing.assert_close(s2[k]["exp_avg"], s1[k]["exp_avg"], rtol=0, atol=0)
    for a, b in zip(r1.alg.actor.parameters(), r2.alg.actor.parameters(), strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    r2.learn(1)  # continues the curve: iteration 4, saved as model_4.pt
    assert r2.history[0]["iteration"] == 4
    assert (tmp_path / "model_4.pt").is_file()
    assert load_checkpoint(tmp_path / "model_4.pt")["iter"] == 4


def test_corrupt_checkpoint_gives_clear_error(trained, tmp_path):
    _, path = trained
    bad = tmp_path / "bad.pt"
    bad.write_bytes(path.read_bytes()[:1000])  # truncated
    with pytest.raises(CheckpointError, match="cannot be read"):
        load_checkpoint(bad)
    with pytest.raises(CheckpointError, match="not found"):
        load_checkpoint(tmp_path / "missing.pt")
    torch.save({"model": torch.zeros(2)}, tmp_path / "other.pt")
    with pytest.raises(CheckpointError, match="lacks"):
        load_checkpoint(tmp_path / "other.pt")


def test_foreign_task_or_variant_is_rejected(trained, tmp_path):
    _, path = trained
    ckpt = load_checkpoint(path)
    check_compatible(ckpt, "Toy-Point-Hybrid-Play", "hybrid")  # the Play twin is fine
    with pytest.raises(CheckpointError, match="variant 'hybrid'.*beyondmimic"):
        check_compatible(ckpt, "Toy-Point-BeyondMimic", "beyondmimic")
    with pytest.raises(CheckpointError, match="trained on task 'Toy-Point-Hybrid'"):
        check_compatible(ckpt, "Toy-Kick-Hybrid", "hybrid")
    r = make_runner(tmp_path, task_id="Toy-Point-BeyondMimic", variant="beyondmimic")
    with pytest.raises(CheckpointError, match="variant"):
        r.load(str(path))


def test_sigint_saves_complete_checkpoint_and_exits_cleanly(tmp_path):
    proc = subprocess.Popen(
        [sys.executable, str(HERE / "support.py"), str(tmp_path), "100000", "0.01"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        cwd=HERE.parent,
    )
    lines = []
    t0 = time.time()
    while time.time() - t0 < 120:
        line = proc.stdout.readline()
        lines.append(line)
        if line.startswith("[train] it     2/"):
            break
    else:
        proc.kill()
        pytest.fail("training did not start:\n" + "".join(lines))
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=120)
    out = "".join(lines) + out
    assert proc.returncode == 0, out
    assert "STATUS interrupted" in out, out
    ckpts = sorted(tmp_path.glob("model_*.pt"))
    assert ckpts, out
    assert not list(tmp_path.glob("*.tmp")), out
    ck = load_checkpoint(ckpts[-1])
    assert ck["iter"] >= 2 and ck["infos"]["variant"] == "hybrid"
    assert "actor_state_dict" in ck and "optimizer_state_dict" in ck
