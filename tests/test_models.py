"""The trained policies committed under ``models/`` (``rl.publish``): each loads as a policy-only
checkpoint, matches its metadata file, and plays from a fresh clone on the CPU."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from hybridmimic_rl.rl.checkpoint import load_checkpoint, sha256_file

ROOT = Path(__file__).resolve().parents[1]
MODELS = sorted((ROOT / "models").glob("*.pt"))


def test_models_folder_is_not_empty():
    assert MODELS, "models/ holds no trained policy (rl.publish writes them)"


@pytest.mark.parametrize("pt", MODELS, ids=lambda p: p.stem)
def test_model_matches_its_metadata(pt):
    meta = json.loads(pt.with_suffix(".json").read_text())
    assert meta["format"] == "hybridmimic-model-1"
    assert meta["sha256"] == sha256_file(pt), (
        f"{pt} differs from the file {pt.with_suffix('.json').name} describes"
    )
    ckpt = load_checkpoint(pt)
    infos = ckpt["infos"]
    assert infos["policy_only"] and "optimizer_state_dict" not in ckpt
    assert infos["task_id"] == meta["task"] == pt.stem
    assert ckpt["iter"] == meta["iterations"] == meta["chunks"][-1]["last_iteration"]
    assert infos["tot_timesteps"] == meta["env_steps"]
    assert infos["source_sha256"] == meta["source_sha256"] == meta["chunks"][-1]["sha256"]
    assert meta["track"] is None or meta["track"]["file"] == f"track_{meta['iterations']}.json"


def test_walk_hybrid_plays_on_the_cpu(tmp_path):
    """The README's promise: ``python play.py --checkpoint models/T1-Walk-Hybrid.pt`` works on a
    fresh clone (mjc backend, no GPU)."""
    pt = ROOT / "models" / "T1-Walk-Hybrid.pt"
    if pt not in MODELS:
        pytest.fail("models/T1-Walk-Hybrid.pt is missing")
    out = tmp_path / "play.rrd"
    cmd = [sys.executable, "play.py", "--checkpoint", str(pt), "--steps", "5", "--device", "cpu"]
    cmd += ["--out", str(out)]
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert out.is_file() and out.stat().st_size > 0
