"""Tracking evaluation (hybridmimic_rl.eval.track) on a tiny CPU checkpoint and hand-made clips.

The success logic is checked against cases whose outcome is known without the policy: with every
termination threshold huge nothing can fail, so each episode must last exactly until the clip's
end from its start phase (the env's time-out rule, replayed here in float32); with tiny
thresholds every episode fails at its first step; a reference that jumps 1 m up at t = 0.8 s
makes the anchor-height termination fire at a step computed by hand from the start phase.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from support import steps_to_clip_end

from hybridmimic_rl.eval.track import REQUIRED_FIELDS, card_beside, evaluate, main
from hybridmimic_rl.rl.checkpoint import sha256_file
from hybridmimic_rl.rl.train_cli import build_setup, run_training
from robots.t1 import constants as C

EPISODES = 4
DT = 0.02
NO_FAIL = [f"terminations.{k}.params.threshold=100" for k in ("anchor_height", "anchor_ori", "ee_height")]


def save_stand_clip(path, frames: int = 76, jump_at: int | None = None, slide_m: float = 0.0) -> str:
    """A standing clip (default pose) of ``(frames - 1) / 50`` s; ``jump_at``: from that frame on the
    whole reference is 1 m higher; ``slide_m``: the standing reference glides that far along x."""
    from hybridmimic_rl.motion import clip_from_trajectory, save_clip

    rp = np.tile([0.0, 0.0, C.DEFAULT_BASE_HEIGHT], (frames, 1))
    rp[:, 0] = np.linspace(0.0, slide_m, frames)
    if jump_at is not None:
        rp[jump_at:, 2] += 1.0
    rq = np.tile([1.0, 0.0, 0.0, 0.0], (frames, 1))
    jp = np.tile(C.DEFAULT_JOINT_POS, (frames, 1))
    save_clip(clip_from_trajectory(rp, rq, jp, 50.0, meta={"name": "stand"}), path)
    return str(path)


@pytest.fixture(scope="module")
def setup(tmp_path_factory) -> dict:
    d = tmp_path_factory.mktemp("track")
    args = [
        "task=T1-ArmWave-BeyondMimic",
        "num_envs=8",
        "num_steps_per_env=4",
        "max_iterations=1",
        "actor.hidden_dims=[32,32]",
        "critic.hidden_dims=[32,32]",
        f"log_root={d / 'logs'}",
    ]
    runner = run_training(build_setup(args, cuda=False), log_dir=d / "run")
    return {
        "dir": d,
        "ckpt": runner.last_saved,
        "stand": save_stand_clip(d / "stand.npz"),
        "jump": save_stand_clip(d / "jump.npz", jump_at=40),
        "slide": save_stand_clip(d / "slide.npz", slide_m=0.6),
    }


def evaluate_on(setup, clip: str, overrides: list[str], **kw) -> dict:
    return evaluate(
        setup["ckpt"], EPISODES, "cpu", "mjc", env_overrides=[f"command.motion={clip}", *overrides], **kw
    )


def test_report_fields_and_no_failure_runs_to_the_clip_end(setup, tmp_path):
    out = tmp_path / "r.json"
    args = [
        "--checkpoint",
        str(setup["ckpt"]),
        "--episodes",
        str(EPISODES),
        "--device",
        "cpu",
        "--backend",
        "mjc",
    ]
    args += [a for o in [f"command.motion={setup['stand']}", *NO_FAIL] for a in ("--env", o)]
    assert main([*args, "--out", str(out)]) == 0
    r = json.loads(out.read_text())
    for key in (
        *REQUIRED_FIELDS,
        "mean_time_to_fall_s",
        "episodes",
        "device",
        "backend",
        "date",
        "checkpoint",
    ):
        assert key in r, key
    ckpt = torch.load(setup["ckpt"], weights_only=True)
    assert r["task"] == "T1-ArmWave-BeyondMimic" and r["gpu"] is None
    assert (r["iterations"], r["env_steps"]) == (1, 8 * 4) and r["train_wall_s"] == ckpt["infos"]["tot_time"]
    assert (r["episodes"], r["device"], r["backend"]) == (EPISODES, "cpu", "mjc")
    assert r["clip_duration_s"] == pytest.approx(1.5)
    assert r["success_rate"] == 1.0 and r["success_rate_from_start"] == 1.0
    assert r["mean_time_to_fall_s"] is None and r["spread"]["falls"] == 0
    ep = r["spread"]["per_episode"]
    assert ep["start_phase_s"] == pytest.approx([0.0, 0.375, 0.75, 1.125])
    want = [steps_to_clip_end(t0, 1.5) * DT for t0 in ep["start_phase_s"]]
    assert ep["length_s"] == pytest.approx(want) and want[0] == pytest.approx(1.5)
    assert r["from_start"]["per_episode"]["length_s"] == pytest.approx([1.5] * EPISODES)
    for key in ("body_pos_err_m", "anchor_pos_err_m", "anchor_ori_err_rad"):
        assert 0.0 <= r[key] < 1.0, key
    # errors average every step but each episode's last: sum over episodes of (length - 1)
    assert r["spread"]["error_samples"] == sum(round(x / DT) - 1 for x in want)
    # the joints against the reference's (eval/joints.py), over the same live steps
    assert 0.0 <= r["joint_rms_err_rad_from_start"] < 1.0
    assert r["from_start"]["joint_rms_err_rad"] == r["joint_rms_err_rad_from_start"]
    assert set(r["spread"]["per_joint"]) == set(C.JOINT_NAMES)


def test_travel_of_a_policy_that_stays_while_the_reference_glides_away(setup):
    """The reference glides 0.6 m along x standing still; the (barely trained) policy keeps its feet
    where they are: it reaches the clip's end (a success), yet it travels a small fraction of the
    reference's way and ends about 0.6 m from it. A standing reference has no travel ratio."""
    r = evaluate_on(setup, setup["slide"], NO_FAIL)
    assert r["success_rate_from_start"] == 1.0
    assert abs(r["travel_ratio_from_start"]) < 0.25, r["travel_ratio_from_start"]
    assert 0.45 < r["final_xy_err_m_from_start"] < 0.75, r["final_xy_err_m_from_start"]
    ep = r["from_start"]["per_episode"]
    assert len(ep["travel_ratio"]) == EPISODES and all(x is not None for x in ep["travel_ratio"])
    # spread starts: the last quarter of the clip glides 0.15 m (>= MIN_TRAVEL_M), each its own share
    assert r["spread"]["travel_episodes"] == EPISODES
    stand = evaluate_on(setup, setup["stand"], NO_FAIL)
    assert stand["travel_ratio_from_start"] is None and stand["from_start"]["travel_episodes"] == 0
    assert stand["final_xy_err_m_from_start"] < 0.2


def test_travel_log_on_hand_made_positions():
    """TravelLog against numbers worked out by hand: the robot goes (0.3, 0.1) while the reference
    goes (0.5, 0); the ratio is 0.3 / 0.5, the final error |(0.3, 0.1) - (0.5, 0)|; an env whose
    episode ended keeps its last live values; a reference that moves 5 cm has no ratio (the robot
    that stayed ends 5 cm from it)."""
    from types import SimpleNamespace

    from hybridmimic_rl.eval.travel import TravelLog, summary

    def env_at(p, r):
        body = lambda xy: torch.tensor([[[x, y, 0.7]] for x, y in xy], dtype=torch.float32)  # noqa: E731
        ns = SimpleNamespace
        return ns(sim=ns(body_pos_w=body(p)), ref=ns(body_pos_w=body(r)))

    log = TravelLog(env_at([(0, 0), (1, 1)], [(0, 0), (1, 1)]))
    log.record(env_at([(0.3, 0.1), (1, 1)], [(0.5, 0), (1.05, 1)]), torch.tensor([True, True]))
    log.record(env_at([(9, 9), (9, 9)], [(9, 9), (9, 9)]), torch.tensor([False, False]))  # both ended
    ratios, err = log.per_episode()
    assert ratios[0] == pytest.approx(0.6, abs=1e-6) and ratios[1] is None
    assert err == pytest.approx([np.hypot(0.2, 0.1), 0.05], abs=1e-6)
    s = summary(ratios, err)
    assert s["travel_ratio"] == pytest.approx(0.6, abs=1e-6) and s["travel_episodes"] == 1
    assert s["final_xy_err_m"] == pytest.approx((np.hypot(0.2, 0.1) + 0.05) / 2, abs=1e-6)


def test_travel_ratio_of_a_trajectory_by_hand():
    """The sim-to-sim table's per-rollout ratio: the reference goes 1 m along x and 0.5 m up
    (height is not travel), the rollout 0.4 m along x and 0.3 m sideways: 0.4; a reference that
    moves 9 cm has none."""
    from hybridmimic_rl.eval.travel import travel_ratio_np

    ref = np.array([[0.0, 0.0, 0.7], [0.5, 0.0, 1.0], [1.0, 0.0, 1.2]])
    pos = np.array([[0.0, 0.0, 0.7], [0.1, 0.2, 0.7], [0.4, 0.3, 0.7]])
    assert travel_ratio_np(pos, ref) == pytest.approx(0.4)
    assert travel_ratio_np(pos, ref * np.array([0.09, 1.0, 1.0])) is None


def test_tiny_thresholds_fail_everything_at_the_first_step(setup):
    tiny = [f"terminations.{k}.params.threshold=1e-6" for k in ("anchor_height", "ee_height")]
    r = evaluate_on(setup, setup["stand"], tiny)
    assert r["success_rate"] == 0.0 and r["success_rate_from_start"] == 0.0
    assert r["spread"]["falls"] == EPISODES and r["mean_time_to_fall_s"] == pytest.approx(DT)
    assert r["spread"]["per_episode"]["fell"] == [True] * EPISODES
    assert r["body_pos_err_m"] is None and r["spread"]["error_samples"] == 0  # no step before the fall


def test_a_fall_is_counted_when_the_reference_jumps(setup):
    """Reference 1 m higher from frame 40 (t = 0.8 s), only the anchor-height termination (0.25 m)
    active: from t0 = 0 the fall is at 0.80 s; from 0.375 s the phase passes frame 39.75 (ref +0.75
    m) after 21 steps; from 0.75 s frame 39.5 after 2 steps; from 1.125 s the robot starts 1 m up
    in the air and falls 0.25 m below its reference after ~0.23 s of free fall."""
    loose = [f"terminations.{k}.params.threshold=100" for k in ("anchor_ori", "ee_height")]
    r = evaluate_on(setup, setup["jump"], loose)
    ep = r["spread"]["per_episode"]
    assert ep["fell"] == [True] * EPISODES and r["success_rate"] == 0.0
    assert ep["length_s"][:3] == pytest.approx([0.80, 0.42, 0.04])
    assert 0.22 <= ep["length_s"][3] <= 0.26
    assert r["mean_time_to_fall_s"] == pytest.approx(np.mean(ep["length_s"]))
    assert r["success_rate_from_start"] == 0.0
    assert r["from_start"]["per_episode"]["length_s"] == pytest.approx([0.80] * EPISODES)
    assert r["from_start"]["mean_time_to_fall_s"] == pytest.approx(0.80)


def test_gpu_from_chunk_json_run_json_or_flag(setup, tmp_path):
    ckpt = tmp_path / "chunk" / "model_1.pt"
    ckpt.parent.mkdir()
    ckpt.write_bytes(setup["ckpt"].read_bytes())
    assert card_beside(ckpt) is None
    (ckpt.parent / "chunk.json").write_text(json.dumps({"card": "NVIDIA H100 80GB HBM3"}))
    assert card_beside(ckpt) == "NVIDIA H100 80GB HBM3"
    run = tmp_path / "run"
    run.mkdir()
    latest = run / "latest.pt"
    latest.write_bytes(ckpt.read_bytes())
    chunks = [
        {"sha256": "0" * 64, "card": "NVIDIA H200"},
        {"sha256": sha256_file(latest), "card": "NVIDIA H100"},
        {"sha256": "1" * 64, "card": "NVIDIA B200"},
    ]
    (run / "run.json").write_text(json.dumps({"chunks": chunks}))
    assert card_beside(latest) == "NVIDIA H200, NVIDIA H100"  # the chunks up to the one that wrote it
    tiny = [f"terminations.{k}.params.threshold=1e-6" for k in ("anchor_height", "ee_height")]
    assert evaluate_on(setup, setup["stand"], tiny, gpu="my card")["gpu"] == "my card"


def test_bad_input_is_one_line_exit_2(setup, tmp_path, capsys):
    assert main(["--checkpoint", str(tmp_path / "none.pt")]) == 2
    assert capsys.readouterr().err.strip() == f"track: error: checkpoint not found: {tmp_path / 'none.pt'}"
    assert main(["--checkpoint", str(setup["ckpt"]), "--env", "terminations.anchor_heigth=1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("track: error: ") and "anchor_heigth" in err and "\n" not in err
