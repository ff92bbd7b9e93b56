"""Chunked training: a real CPU run cut by scripts/gpu_chunk.sh, resumed, joined; refusals; events.

Chunk 1 ends by itself after 2 iterations, chunk 2 resumes from the joined ``latest.pt`` and is cut
by the script's SIGINT at its wall budget (``timeout -s INT``), as on the GPU device.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from hybridmimic_rl.rl.checkpoint import sha256_file
from hybridmimic_rl.rl.chunks import main as chunks_main
from hybridmimic_rl.rl.chunks import split_suffixes
from hybridmimic_rl.rl.run_metrics import (
    EventsError,
    chunk_rows,
    extra_tags,
    iteration_steps,
    read_csv,
    read_scalars,
)

ROOT = Path(__file__).resolve().parents[1]
TASK = "T1-ArmWave-BeyondMimic"
ENVS, STEPS = 8, 4
TINY = [
    f"num_envs={ENVS}",
    f"num_steps_per_env={STEPS}",
    "actor.hidden_dims=[32,32]",
    "critic.hidden_dims=[32,32]",
]
WALL_CUT = 20  # s: chunk 2 is stopped by SIGINT after this (env build ~4 s, then ~0.1 s per iteration)


def run_chunk(out: Path, tmp: Path, wall: int, args: list[str], resume: Path | None = None) -> None:
    env = {
        **os.environ,
        "TASK": TASK,
        "RUN": "t",
        "WALL": str(wall),
        "OUT": str(out),
        "SKIP_STAGE_CHECK": "1",
        "PYTHON": sys.executable,
        "CHUNK_TMP": str(tmp),
        "OMP_NUM_THREADS": "1",
        "MKL_NUM_THREADS": "1",
    }
    if resume is not None:
        env["RESUME"] = str(resume)
    r = subprocess.run(
        ["bash", "scripts/gpu_chunk.sh", *TINY, *args],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=wall + 120,
    )
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]


@pytest.fixture(scope="module")
def chunked(tmp_path_factory) -> dict[str, Path]:
    """Two real chunks; ``run1``: a run of chunk 1 only; ``run``: both chunks joined."""
    d = tmp_path_factory.mktemp("chunks")
    run_chunk(d / "c1", d / "t1", 300, ["max_iterations=2"])
    assert chunks_main(["join", str(d / "c1"), str(d / "run1")]) == 0
    shutil.copytree(d / "run1", d / "run")
    run_chunk(d / "c2", d / "t2", WALL_CUT, [], resume=d / "run" / "latest.pt")
    assert chunks_main(["join", str(d / "c2"), str(d / "run")]) == 0
    return {"dir": d, "c1": d / "c1", "c2": d / "c2", "run1": d / "run1", "run": d / "run"}


PROGRESS = re.compile(
    r"\[train\] it\s+(\d+)/\d+ \| step reward\s+(\S+) \| tracking\s+(\S+) \| falls/1k\s+(\S+)"
)


def test_cut_and_resumed_run_continues(chunked, capsys):
    run = chunked["run"]
    meta2 = json.loads((chunked["c2"] / "chunk.json").read_text())
    assert meta2["train_rc"] == 124, "chunk 2 should have been stopped by the wall budget's SIGINT"
    assert meta2["resume_sha256"] == sha256_file(chunked["run1"] / "latest.pt")
    info = json.loads((run / "run.json").read_text())
    n = info["chunks"][-1]["last_iteration"]
    assert [c["first_iteration"] for c in info["chunks"]] == [1, 3] and n > 2
    ckpt = torch.load(run / "latest.pt", weights_only=True)
    assert ckpt["iter"] == n and (run / f"model_{n}.pt").is_file() and (run / "model_2.pt").is_file()
    assert sha256_file(run / "latest.pt") == sha256_file(run / f"model_{n}.pt")

    m = read_csv(run / "metrics.csv")
    it = np.array(m["iteration"])
    assert it.tolist() == list(range(1, n + 1))
    assert m["chunk"] == [1.0, 1.0] + [2.0] * (n - 2)
    assert np.array_equal(m["env_steps"], it * ENVS * STEPS)
    assert ckpt["infos"]["tot_timesteps"] == n * ENVS * STEPS
    wall = np.array(m["wall_s"])
    assert np.all(np.diff(wall) > 0)
    t1 = torch.load(run / "model_2.pt", weights_only=True)["infos"]["tot_time"]
    assert wall[1] == pytest.approx(t1, rel=1e-5) and wall[-1] == pytest.approx(
        ckpt["infos"]["tot_time"], rel=1e-5
    )
    per_it = np.array(m["collection_time_s"]) + np.array(m["learning_time_s"])
    assert np.allclose(np.diff(wall), per_it[1:], atol=1e-5)
    for col in (
        "mean_step_reward",
        "mean_episode_length",
        "falls_per_1k_steps",
        "tracking_per_step",
        "value_loss",
        "learning_rate",
        "action_std",
        "reward_anchor_pos",
        "reward_body_pos",
        "reward_action_rate",
        "episode_termination_time_out",
        "metrics_sampling_entropy",
    ):
        assert col in m, col
    # independent reference: the runner's own progress lines of both chunks (printed to 4 decimals)
    lines = (run / "train.log").read_text()
    seen = {int(g[0]): g[1:] for g in PROGRESS.findall(lines)}
    assert sorted(seen) == list(range(1, n + 1))
    for i, (rew, track, falls) in seen.items():
        assert m["mean_step_reward"][i - 1] == pytest.approx(float(rew), abs=6e-5)
        assert m["tracking_per_step"][i - 1] == pytest.approx(float(track), abs=6e-5)
        assert m["falls_per_1k_steps"][i - 1] == pytest.approx(float(falls), abs=0.06)
    assert "resumed" in (run / "chunks" / "002" / "train.log").read_text()

    assert chunks_main(["status", str(run)]) == 0
    out = capsys.readouterr().out
    assert f"iterations 1..{n}" in out and f"{n * ENVS * STEPS:,} env steps" in out and "rc 124" in out


def copy_chunk(src: Path, dest: Path, **meta_changes) -> Path:
    shutil.copytree(src, dest)
    meta = json.loads((dest / "chunk.json").read_text())
    meta.update(meta_changes)
    (dest / "chunk.json").write_text(json.dumps(meta))
    return dest


def resplit(chunk: Path, ckpt: dict | None = None, part_bytes: int | None = None) -> None:
    """Rewrite a chunk's parts (optionally another checkpoint / part size), updating chunk.json."""
    whole = chunk / "whole.pt"
    if ckpt is None:
        whole.write_bytes(b"".join(p.read_bytes() for p in sorted(chunk.glob("ckpt.pt.part.*"))))
    else:
        torch.save(ckpt, whole)
    data = whole.read_bytes()
    size = part_bytes or len(data)
    for p in chunk.glob("ckpt.pt.part.*"):
        p.unlink()
    for suffix, i in zip(split_suffixes(), range(0, len(data), size), strict=False):
        (chunk / f"ckpt.pt.part.{suffix}").write_bytes(data[i : i + size])
    meta = json.loads((chunk / "chunk.json").read_text())
    meta.update(part_bytes=size, checkpoint_bytes=len(data), checkpoint_sha256=sha256_file(whole))
    (chunk / "chunk.json").write_text(json.dumps(meta))
    whole.unlink()


def refused(capsys, chunk: Path, run: Path, *needles: str) -> None:
    before = sorted(p.name for p in run.iterdir()) if run.exists() else None
    assert chunks_main(["join", str(chunk), str(run)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("chunks: error: ") and "\n" not in err, err
    for s in needles:
        assert s in err, err
    after = sorted(p.name for p in run.iterdir()) if run.exists() else None
    assert after == before  # nothing written


def test_refuses_truncated_or_missing_parts(chunked, capsys, tmp_path):
    c = copy_chunk(chunked["c1"], tmp_path / "trunc")
    part = c / "ckpt.pt.part.aa"
    part.write_bytes(part.read_bytes()[:1000])
    refused(capsys, c, tmp_path / "new", "checkpoint_bytes", str(c))
    c = copy_chunk(c, tmp_path / "trunc_old", checkpoint_bytes=None, checkpoint_sha256=None)
    refused(capsys, c, tmp_path / "new", "does not load")
    c = copy_chunk(chunked["c1"], tmp_path / "gap")
    resplit(c, part_bytes=100_000)
    assert (c / "ckpt.pt.part.ad").is_file()
    (c / "ckpt.pt.part.ab").unlink()
    refused(capsys, c, tmp_path / "new", "ckpt.pt.part.ab is missing")
    c = copy_chunk(chunked["c1"], tmp_path / "short_middle")
    resplit(c, part_bytes=100_000)
    (c / "ckpt.pt.part.ab").write_bytes(b"x" * 10)
    refused(capsys, c, tmp_path / "new", "ckpt.pt.part.ab", "truncated part")
    c = copy_chunk(chunked["c1"], tmp_path / "none")
    for p in c.glob("ckpt.pt.part.*"):
        p.unlink()
    refused(capsys, c, tmp_path / "new", "no checkpoint parts")


def test_refuses_other_task(chunked, capsys, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(chunked["run1"], run)
    c = copy_chunk(chunked["c2"], tmp_path / "walk", task="T1-Walk-BeyondMimic")
    refused(capsys, c, run, "chunk.json task 'T1-Walk-BeyondMimic'", TASK)
    ckpt = torch.load(chunked["run"] / "latest.pt", weights_only=True)
    ckpt["infos"]["task_id"] = "T1-Walk-BeyondMimic"
    resplit(c, ckpt)
    refused(capsys, c, run, "task 'T1-Walk-BeyondMimic'", f"of task '{TASK}'")


def test_refuses_chunk_that_does_not_continue(chunked, capsys, tmp_path):
    refused(capsys, chunked["c2"], tmp_path / "fresh", "starts at iteration 3", "ends at iteration 0")
    run = tmp_path / "run"
    shutil.copytree(chunked["run"], run)
    refused(capsys, chunked["c1"], run, "starts at iteration 1")
    refused(capsys, chunked["c2"], run, "starts at iteration 3")
    run1 = tmp_path / "run1"
    shutil.copytree(chunked["run1"], run1)
    c = copy_chunk(chunked["c2"], tmp_path / "other_resume", resume_sha256="0" * 64)
    refused(capsys, c, run1, "resumed from", "latest.pt")
    c = copy_chunk(chunked["c2"], tmp_path / "steps")
    ckpt = torch.load(chunked["run"] / "latest.pt", weights_only=True)
    ckpt["infos"]["tot_timesteps"] += 1
    resplit(c, ckpt)
    refused(capsys, c, run1, "env-step count does not continue")


def test_cli_error_is_one_line_exit_2(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    r = subprocess.run(
        [sys.executable, "-m", "hybridmimic_rl.rl.chunks", "join", str(tmp_path / "nope")],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2
    assert r.stderr.strip() == f"chunks: error: chunk folder not found: {tmp_path / 'nope'}"


def test_events_reader_and_rows_against_summarywriter(tmp_path):
    """A hand-written event file (torch's SummaryWriter, as rsl-rl's logger): values, iteration
    range, the Hybrid term columns, and env steps / wall time continued from the chunks before."""
    from torch.utils.tensorboard import SummaryWriter

    w = SummaryWriter(log_dir=str(tmp_path))
    for it in range(5, 9):
        w.add_scalar("Perf/collection_time", 0.5 + it, it)
        w.add_scalar("Perf/learning_time", 0.25, it)
        w.add_scalar("Reward/grf", 0.01 * it, it)
        w.add_scalar("Reward/anchor_pos", 0.1, it)
        w.add_scalar("Train/mean_reward/time", 3.0, 100 + it)  # rsl-rl's curve against int(tot_time)
        if it == 7:
            w.add_scalar("Train/mean_episode_length", 40.0, it)
            w.add_scalar("Episode_Termination/time_out", 2.0, it)
    w.close()
    path = next(tmp_path.glob("events.out.tfevents.*"))
    s = read_scalars(path)
    assert "Train/mean_reward/time" not in s
    assert [v for v, _ in s["Reward/grf"].values()] == pytest.approx([0.05, 0.06, 0.07, 0.08])
    assert iteration_steps(s, path) == (5, 9)
    tags = extra_tags(s)
    assert tags == ["Reward/anchor_pos", "Reward/grf", "Episode_Termination/time_out"]
    rows = chunk_rows(
        s, 3, 5, 9, env_steps_before=1000, wall_before=10.0, steps_per_iteration=64, policy_dt=0.02, tags=tags
    )
    assert [r["iteration"] for r in rows] == [6, 7, 8, 9]
    assert [r["env_steps"] for r in rows] == [1064, 1128, 1192, 1256]
    assert [r["wall_s"] for r in rows] == pytest.approx(np.cumsum([5.75, 6.75, 7.75, 8.75]) + 10.0)
    assert [r["reward_grf"] for r in rows] == pytest.approx([0.05, 0.06, 0.07, 0.08])
    assert [r["mean_episode_length_s"] for r in rows] == [None, None, pytest.approx(0.8), None]
    assert rows[2]["episode_termination_time_out"] == 2.0 and rows[0]["episode_termination_time_out"] is None
    del s["Perf/collection_time"][6]
    with pytest.raises(EventsError, match=r"iterations missing .*\[7\]"):
        iteration_steps(s, path)


def test_plots_and_time_to(chunked, tmp_path, capsys):
    """PNGs of the joined CPU run overlaid with a hand-made Hybrid run; the time-to helper."""
    from hybridmimic_rl.eval.curves import main as plot_main
    from hybridmimic_rl.eval.curves import time_to, trailing_mean
    from hybridmimic_rl.rl.run_metrics import write_csv

    hyb = tmp_path / "hyb"
    hyb.mkdir()
    (hyb / "run.json").write_text(json.dumps({"run": "h", "task": "T1-Walk-Hybrid", "variant": "hybrid"}))
    rows = [
        {
            "iteration": i,
            "chunk": 1 + i // 3,
            "env_steps": 64 * i,
            "wall_s": 0.5 * i,
            "reward_grf": 0.01 * i,
            "falls_per_1k_steps": 10.0 - i,
        }
        for i in range(1, 7)
    ]
    cols = ["iteration", "chunk", "env_steps", "wall_s", "reward_grf", "falls_per_1k_steps"]
    write_csv(hyb / "metrics.csv", cols, rows)
    out = tmp_path / "img"
    assert (
        plot_main([str(chunked["run"]), str(hyb), "--out", str(out), "--time-to", "falls_per_1k_steps<6.5"])
        == 0
    )
    names = sorted(p.name for p in out.iterdir())
    assert names == [
        "curves_env_steps.png",
        "curves_wall.png",
        "hybrid_terms_env_steps.png",
        "hybrid_terms_wall.png",
    ]
    assert all((out / n).stat().st_size > 10_000 for n in names)
    text = capsys.readouterr().out
    assert (
        "falls_per_1k_steps<6.5 | h (T1-Walk-Hybrid): 0.03 min of training, 256 env steps" in text
    )  # it 4: 2 s
    nan = float("nan")
    assert time_to(np.arange(5.0), np.array([nan, 0.2, 0.6, 0.4, 0.9]), 0.5) == 2.0
    assert time_to(np.arange(3.0), np.array([3.0, 2.0, 1.0]), 0.5, above=False) is None
    assert trailing_mean(np.array([1.0, nan, 3.0, 5.0]), 2).tolist() == [1.0, 1.0, 3.0, 4.0]
    # a trailing window counts once it is full (falls 9, 8, 7, ...: trailing means over 3 are 9 at
    # iteration 1, 8.5 at 2, 8 at 3): "<9" holds from iteration 1 on, but counts at 3 (192 steps)
    args = [str(hyb), "--out", str(out), "--smooth", "3", "--time-to", "falls_per_1k_steps<9"]
    assert plot_main(args) == 0
    line = "falls_per_1k_steps<9 | h (T1-Walk-Hybrid): 0.03 min of training, 192 env steps"
    assert line in capsys.readouterr().out
    assert plot_main([str(hyb), "--out", str(out), "--time-to", "nope>1"]) == 2
    assert "no run has column 'nope'" in capsys.readouterr().err


def test_publish_policy_only_and_resume_from_it(chunked, tmp_path, capsys):
    """``rl.publish``: models/<task>.pt has the weights without the optimiser, loads and plays like the
    full file, and a chunk resumed from it (fresh optimiser at the stored lr) joins the run and
    continues its iteration and env-step counts."""
    from hybridmimic_rl.rl.checkpoint import load_checkpoint
    from hybridmimic_rl.rl.policy import load_policy
    from hybridmimic_rl.rl.publish import main as publish_main

    run = tmp_path / "run"
    shutil.copytree(chunked["run1"], run)
    assert publish_main([str(run), "--models", str(tmp_path / "models")]) == 0
    pt, meta_path = tmp_path / "models" / f"{TASK}.pt", tmp_path / "models" / f"{TASK}.json"
    full = torch.load(run / "latest.pt", weights_only=True)
    small = load_checkpoint(pt)
    assert "optimizer_state_dict" not in small and small["infos"]["policy_only"]
    assert small["iter"] == full["iter"] == 2
    for net in ("actor_state_dict", "critic_state_dict"):
        assert small[net].keys() == full[net].keys()
        assert all(torch.equal(small[net][k], full[net][k]) for k in full[net])
    lr = full["optimizer_state_dict"]["param_groups"][0]["lr"]
    assert small["infos"]["learning_rate"] == pytest.approx(lr)
    assert pt.stat().st_size < 0.6 * (run / "latest.pt").stat().st_size
    meta = json.loads(meta_path.read_text())
    assert meta["sha256"] == sha256_file(pt) and meta["source_sha256"] == sha256_file(run / "latest.pt")
    assert meta["iterations"] == 2 and meta["env_steps"] == 2 * ENVS * STEPS
    obs = torch.zeros(1, full["actor_state_dict"]["mlp.0.weight"].shape[1])
    act_full, _ = load_policy(full, device="cpu")
    act_small, _ = load_policy(small, device="cpu")
    groups = {g: obs for g in act_full.obs_groups}
    assert torch.equal(act_full(groups), act_small(groups))

    run_chunk(tmp_path / "c", tmp_path / "t", 300, ["max_iterations=1"], resume=pt)
    log = (tmp_path / "c" / "train.log").read_text()
    assert "policy-only file: fresh optimiser" in log and f"lr {lr:.3e}" in log
    assert chunks_main(["join", str(tmp_path / "c"), str(run)]) == 0
    info = json.loads((run / "run.json").read_text())
    assert [c["first_iteration"] for c in info["chunks"]] == [1, 3]
    resumed = torch.load(run / "latest.pt", weights_only=True)
    assert resumed["iter"] == 3 and resumed["infos"]["tot_timesteps"] == 3 * ENVS * STEPS
    assert "optimizer_state_dict" in resumed  # the continued run saves full checkpoints again
    # resumed from neither latest.pt nor the published file: still refused
    run2 = tmp_path / "run2"
    shutil.copytree(chunked["run1"], run2)
    assert publish_main([str(run2), "--models", str(tmp_path / "models2")]) == 0
    other = copy_chunk(tmp_path / "c", tmp_path / "c_other", resume_sha256="0" * 64)
    capsys.readouterr()
    refused(capsys, other, run2, "which is not", "latest.pt")
