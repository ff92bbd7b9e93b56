"""Publish a joined GPU run as a policy-only file under ``models/`` (committed; one file per run).

``python -m hybridmimic_rl.rl.publish RUN_DIR [--models models]`` cuts ``RUN_DIR/latest.pt`` down
to a policy-only checkpoint (:func:`hybridmimic_rl.rl.checkpoint.policy_only`: actor / critic
weights and normalisers, no optimiser state, about a third of the size) and writes, replacing
what was there::

    models/<task>.pt     the policy: ``play.py --checkpoint``, ``export.py``, the eval tools and
                         ``train.py resume=`` (a fresh optimiser at the stored iteration count,
                         step / time totals and learning rate) take it as they take a full file
    models/<task>.json   where it came from: run, iterations, env steps, training wall time, the
                         card, every chunk's record, the sha256 of both files, and the run's
                         newest tracking evaluation (``track_<iter>.json`` beside run.json)

and records the published file in ``RUN_DIR/run.json`` (``published``), so that a chunk resumed
from the models/ file joins the run as one resumed from ``latest.pt`` does.
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
from pathlib import Path

from hybridmimic_rl.rl.checkpoint import (
    CheckpointError,
    atomic_torch_save,
    atomic_write_text,
    load_checkpoint,
    policy_only,
    sha256_file,
)
from hybridmimic_rl.rl.chunks import ChunkError, load_run

MODEL_FORMAT = "hybridmimic-model-1"
TRACK_KEYS = ("success_rate", "success_rate_from_start", "body_pos_err_m", "anchor_pos_err_m",
              "anchor_ori_err_rad", "mean_time_to_fall_s", "episodes", "backend", "device")  # fmt: skip


def newest_track(run_dir: Path, iteration: int) -> dict | None:
    """The run's ``track_<iteration>.json`` (the published checkpoint's own evaluation), if any."""
    path = run_dir / f"track_{iteration}.json"
    if not path.is_file():
        return None
    rep = json.loads(path.read_text())
    return {"file": path.name, **{k: rep.get(k) for k in TRACK_KEYS}}


def publish(run_dir: str | Path, models_dir: str | Path = "models", log=print) -> tuple[Path, Path]:
    """Write ``models/<task>.pt`` and ``.json`` from the run's ``latest.pt`` (see module docstring)."""
    run_dir, models_dir = Path(run_dir), Path(models_dir)
    run = load_run(run_dir)
    if run is None or not run["chunks"]:
        raise ChunkError(f"{run_dir}: no run.json with chunks (not a joined run folder)")
    if models_dir.exists() and not models_dir.is_dir():
        raise ChunkError(f"--models {models_dir} exists and is not a folder")
    latest = run_dir / "latest.pt"
    try:
        ckpt = load_checkpoint(latest)
    except CheckpointError as e:
        raise ChunkError(str(e)) from e
    last = run["chunks"][-1]
    source_sha = sha256_file(latest)
    if source_sha != last["sha256"]:
        raise ChunkError(f"{latest}: sha256 differs from run.json's last chunk ({last['checkpoint']})")
    small = policy_only(ckpt, source_sha256=source_sha)
    models_dir.mkdir(parents=True, exist_ok=True)
    task = run["task"]
    pt, meta_path = models_dir / f"{task}.pt", models_dir / f"{task}.json"
    atomic_torch_save(small, pt)
    sha = sha256_file(pt)
    meta = {
        "format": MODEL_FORMAT,
        "task": task,
        "variant": run["variant"],
        "run": run["run"],
        "iterations": int(ckpt["iter"]),
        "env_steps": int(last["env_steps"]),
        "train_wall_s": float(last["train_wall_s"]),
        "cards": sorted({c.get("card") or "?" for c in run["chunks"]}),
        "sha256": sha,
        "source_checkpoint": last["checkpoint"],
        "source_sha256": source_sha,
        "learning_rate": small["infos"].get("learning_rate"),
        "published_utc": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "track": newest_track(run_dir, int(ckpt["iter"])),
        "chunks": run["chunks"],
    }
    atomic_write_text(meta_path, json.dumps(meta, indent=1) + "\n")
    run["published"] = {"path": str(pt), "sha256": sha, "source_sha256": source_sha}
    atomic_write_text(run_dir / "run.json", json.dumps(run, indent=1))
    mb = pt.stat().st_size / 1e6
    minutes = meta["train_wall_s"] / 60
    log(f"[publish] {pt} ({mb:.1f} MB, iteration {ckpt['iter']}, {minutes:.1f} min) and {meta_path}")
    return pt, meta_path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m hybridmimic_rl.rl.publish", description=__doc__.split("\n")[0]
    )
    p.add_argument("run_dir", nargs="+", help="joined run folder(s) (runs/<run>)")
    p.add_argument("--models", default="models", help="output folder (default: models)")
    a = p.parse_args(argv)
    try:
        for run_dir in a.run_dir:
            publish(run_dir, a.models)
    except ChunkError as e:
        print(f"publish: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
