"""Data-parallel training on CPU with gloo (issue 8): 2 ranks end with identical parameters.

Run as a worker by torchrun (``python -m torch.distributed.run --nproc_per_node=2
tests/test_distributed.py OUT_DIR``): each rank trains the toy env with its *own* seed for two
iterations and writes its actor/critic parameters and normaliser statistics to OUT_DIR.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
from pathlib import Path

import torch

HERE = Path(__file__).resolve().parent


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _torchrun(args: list[str], timeout: int = 300) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("WORLD_SIZE", "RANK", "LOCAL_RANK")}
    env["OMP_NUM_THREADS"] = "1"
    cmd = [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--nproc_per_node=2",
        "--master_addr=127.0.0.1",
        f"--master_port={_free_port()}",
        *args,
    ]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=HERE.parent, env=env)


def _state(path: Path) -> dict:
    return torch.load(path, weights_only=True)


def test_gloo_two_ranks_hold_identical_parameters(tmp_path):
    res = _torchrun([str(HERE / "test_distributed.py"), str(tmp_path)])
    assert res.returncode == 0, res.stdout[-4000:] + res.stderr[-4000:]
    s0, s1 = _state(tmp_path / "rank0.pt"), _state(tmp_path / "rank1.pt")
    assert s0["iteration"] == s1["iteration"] == 2
    for key in s0["actor"]:
        torch.testing.assert_close(s0["actor"][key], s1["actor"][key], rtol=0, atol=0, msg=key)
    for key in s0["critic"]:
        torch.testing.assert_close(s0["critic"][key], s1["critic"][key], rtol=0, atol=0, msg=key)
    # The ranks saw different data (own seeds): the normaliser count is the sum over both ranks.
    assert int(s0["actor"]["obs_normalizer.count"]) == 2 * 2 * 16 * 4
    assert s0["lr"] == s1["lr"]
    assert s0["obs_first"] != s1["obs_first"]
    # Only rank 0 writes checkpoints.
    assert (tmp_path / "logs" / "model_2.pt").is_file()
    assert s0["saved"] and not s1["saved"]


def test_gloo_train_cli_on_hybrid_task(tmp_path):
    """The train.py code path (build_setup + run_training, distributed=true) on MimicEnv, 2 ranks."""
    from support import make_sway_clip

    clip = make_sway_clip(tmp_path / "sway.npz")
    res = _torchrun([str(HERE / "test_distributed.py"), str(tmp_path), "train", clip])
    assert res.returncode == 0, res.stdout[-4000:] + res.stderr[-4000:]
    s0, s1 = _state(tmp_path / "rank0.pt"), _state(tmp_path / "rank1.pt")
    assert s0["iteration"] == s1["iteration"] == 2
    for part in ("actor", "critic"):
        for key in s0[part]:
            torch.testing.assert_close(s0[part][key], s1[part][key], rtol=0, atol=0, msg=f"{part}.{key}")
    assert int(s0["actor"]["obs_normalizer.count"]) == 2 * 2 * 8 * 2  # ranks x iterations x steps x envs
    assert s0["obs_first"] != s1["obs_first"]  # each rank its own envs (seed + rank)
    assert s0["saved"] and not s1["saved"]
    assert "[train] it     2/2" in res.stdout and "2 rank(s)" in res.stdout


def _train_worker(out: Path, clip: str) -> None:
    from support import tiny_args

    from hybridmimic_rl.rl.train_cli import build_setup, run_training

    rank = int(os.environ["RANK"])
    setup = build_setup(
        tiny_args(clip, out / "logs", extra=("distributed=true", "dist_backend=gloo")), cuda=False
    )
    r = run_training(setup, log_dir=out / "run")
    torch.save(
        {
            "actor": r.alg.actor.state_dict(),
            "critic": r.alg.critic.state_dict(),
            "iteration": r.current_learning_iteration,
            "saved": r.last_saved is not None,
            # the robot anchor's x (privileged term p of the newest critic frame: its last 18 values)
            "obs_first": float(r.env.get_observations()["critic"][0, -18 + 3]),
        },
        out / f"rank{rank}.pt",
    )
    from hybridmimic_rl.rl.distributed import shutdown_distributed

    shutdown_distributed()


def _worker(out: Path) -> None:
    from support import make_runner

    rank = int(os.environ["RANK"])
    r = make_runner(out / "logs" if rank == 0 else None, num_envs=4, seed=100 + rank)
    obs_first = r.env.get_observations()["policy"][0, 0].item()
    r.learn(2)
    torch.save(
        {
            "actor": r.alg.actor.state_dict(),
            "critic": r.alg.critic.state_dict(),
            "iteration": r.current_learning_iteration,
            "lr": r.alg.learning_rate,
            "obs_first": obs_first,
            "saved": r.last_saved is not None,
        },
        out / f"rank{rank}.pt",
    )
    from hybridmimic_rl.rl.distributed import shutdown_distributed

    shutdown_distributed()


if __name__ == "__main__":
    sys.path[:0] = [str(HERE), str(HERE.parent)]  # the repo root: `tasks` is a top-level package
    if len(sys.argv) > 2 and sys.argv[2] == "train":
        _train_worker(Path(sys.argv[1]), sys.argv[3])
    else:
        _worker(Path(sys.argv[1]))
