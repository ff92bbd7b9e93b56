"""Sim-to-sim evaluation (paper Sec. V, metrics (a)-(e)): CLI end to end, pipeline consistency
(training env vs deploy loop on identical physics), falls, input and option errors. The shifts
themselves: tests/test_eval_shifts.py; the table and figures: tests/test_eval_table.py."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from hybridmimic_rl.eval import sim2sim as S
from hybridmimic_rl.eval.deploy import DeployCfg, run_deploy
from hybridmimic_rl.eval.metrics import BaseTrajectory, tracking_metrics
from hybridmimic_rl.eval.shifts import ShiftCfg
from hybridmimic_rl.motion import load_clip
from hybridmimic_rl.rl.checkpoint import load_checkpoint
from hybridmimic_rl.rl.export import export_checkpoint
from robots.t1 import constants as C

KEYS = [k for k, _ in S.COLUMNS]
NOMINAL = ShiftCfg(names=())


def make_rising_clip(path) -> str:
    """Standing pose whose reference trunk rises 0.5 m over 3 s: the robot cannot follow, so the
    anchor-height criterion (|z - z_ref| > 0.25 m) fires at ~1.5 s in both rollouts."""
    from hybridmimic_rl.motion import clip_from_trajectory, save_clip

    T, fps = 150, 50.0
    t = np.arange(T) / fps
    rp = np.stack([0 * t, 0 * t, C.DEFAULT_BASE_HEIGHT + 0.5 * t / t[-1]], axis=1)
    rq = np.tile([1.0, 0.0, 0.0, 0.0], (T, 1))
    jp = np.tile(C.DEFAULT_JOINT_POS, (T, 1))
    save_clip(clip_from_trajectory(rp, rq, jp, fps, meta={"name": "rising"}), path)
    return str(path)


@pytest.fixture(scope="module")
def trained(tmp_path_factory, tiny_checkpoint, sway_clip_path):
    return tmp_path_factory.mktemp("sim2sim"), tiny_checkpoint, sway_clip_path


def test_cli_writes_five_metrics_per_run_and_summary(trained, capsys):
    d, ck, _ = trained
    out = d / "report.json"
    argv = ["--checkpoint", str(ck), "--runs", "2", "--steps", "25", "--controller-hz", "350"]
    rc = S.main(argv + ["--out", str(out), "--markdown", "--export-dir", str(d / "exp_cli")])
    assert rc == 0
    rep = json.loads(out.read_text())
    assert rep["format"] == S.REPORT_FORMAT and rep["steps"] == 25 and rep["controller_hz"] == 350.0
    assert rep["shifts"] == ["base"] and rep["model"] == "mujoco" and rep["successes"] == 2
    assert rep["train_env"] == {"backend": "mjc", "device": "cpu"} and rep["is_training_clip"] is True
    assert len(rep["runs"]) == 2 and rep["runs_scored"] == 2 and not rep["any_truncated"]
    for i, r in enumerate(rep["runs"]):
        assert list(r["metrics"]) == KEYS and all(np.isfinite(v) and v >= 0 for v in r["metrics"].values())
        assert r["shifts"]["base"]["seed"] == i and 0.8 <= r["shifts"]["base"]["foot_friction"] <= 1.2
        assert r["success"] and r["deploy"]["controller_hz"] == 350.0 and r["deploy"]["physics_dt"] == 0.002
    # different seeds → different perturbed robots → different errors; summary = mean/std over them
    assert rep["runs"][0]["shifts"] != rep["runs"][1]["shifts"]
    for k in KEYS:
        vals = np.array([r["metrics"][k] for r in rep["runs"]])
        assert rep["summary"][k]["mean"] == pytest.approx(vals.mean())
        assert rep["summary"][k]["std"] == pytest.approx(vals.std())
    table = capsys.readouterr().out
    header = next(line for line in table.splitlines() if line.startswith("| Run"))
    assert [c.strip() for c in header.strip("|").split("|")][1:] == [t for _, t in S.COLUMNS]
    assert "mean ± std (2 runs)" in table


def test_training_env_and_deploy_agree_on_identical_physics(trained):
    """Same MuJoCo model, same policy, no perturbation: the Play-twin rollout (torch float32
    controller, mjc backend) and the deploy rollout (ONNX + numpy float64 controller, MuJoCo C)
    agree to float32 noise over the whole 3 s clip (measured: ~2e-8 m, ~6e-8 m/s). Any mismatch of
    observation layout, action decoding, timing or initial state shows up orders of magnitude
    above the bound: a controller at 350 Hz instead of 500 Hz is already >10x above it."""
    d, ck, clip_path = trained
    clip = load_clip(clip_path)
    onnx_path, meta_path = export_checkpoint(ck, d / "exp_consistency")
    steps = S.clip_steps((clip.joint_pos.shape[0] - 1) / clip.fps, 0.02, None)
    assert steps == 148
    train, q_train = S.train_rollout(load_checkpoint(ck), clip, steps, "mjc", "cpu")
    ev = run_deploy(onnx_path, meta_path, clip, DeployCfg(controller_hz=500.0, steps=steps))
    m = tracking_metrics(train, ev.base).as_dict()
    bound = 1e-5
    assert all(v < bound for v in m.values()), m
    np.testing.assert_allclose(q_train, ev.logs["q"], atol=bound)
    np.testing.assert_allclose(train.pos[:10], ev.base.pos[:10], atol=1e-6)  # the first steps
    ev350 = run_deploy(onnx_path, meta_path, clip, DeployCfg(controller_hz=350.0, steps=steps))
    m350 = tracking_metrics(train, ev350.base).as_dict()
    assert max(m350.values()) > 10 * bound, m350


def test_fall_is_reported_and_metrics_use_the_common_length(trained, tmp_path):
    d, ck, _ = trained
    rising = make_rising_clip(tmp_path / "rising.npz")
    cfg = S.Sim2SimCfg(
        runs=1, motion=rising, allow_other_motion=True, shifts=NOMINAL, export_dir=str(tmp_path / "e")
    )
    logs: list[str] = []
    rep = S.evaluate(ck, cfg, log=logs.append)
    assert rep["is_training_clip"] is False and any("not the training clip" in s for s in logs)
    r = rep["runs"][0]
    # reference z - robot z > 0.25 m once z_ref - z0 > 0.25 (t ≈ 1.49 s) while the robot stays put
    assert r["eval_fell_at_s"] == pytest.approx(1.5, abs=0.1)
    assert r["train_fell_at_s"] == pytest.approx(r["eval_fell_at_s"], abs=0.05)
    assert r["truncated"] and r["common_steps"] < r["steps"] == rep["steps"] and not r["success"]
    assert r["common_steps"] == round(min(r["eval_fell_at_s"], r["train_fell_at_s"]) / 0.02) - 1
    assert rep["any_truncated"] and rep["summary"] is not None
    table = S.markdown_table(rep)
    assert "0 (truncated)" in table and "eval rollout fell at t = " in table
    assert f"first {r['common_steps']} of {r['steps']} steps" in table


def test_score_run_truncates_at_the_first_fall():
    T = 12
    time = 0.02 * np.arange(1, T + 1)
    pos = np.tile([0.0, 0.0, 0.65], (T, 1))
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (T, 1))
    ref = BaseTrajectory(pos, quat, np.zeros((T, 3)), np.zeros((T, 3)))
    train = BaseTrajectory(pos + [0.01, 0, 0], quat, np.zeros((T, 3)), np.zeros((T, 3)))
    low = pos.copy()
    low[7:, 2] = 0.3  # fell: trunk 0.35 m below the reference from frame 7
    yaw = np.tile([np.cos(0.05), 0.0, 0.0, np.sin(0.05)], (T, 1))
    ev = BaseTrajectory(low, yaw, np.zeros((T, 3)), np.zeros((T, 3)))
    cfg = S.Sim2SimCfg()
    r = S.score_run(train, ev, ref, time, cfg)
    assert r["eval_fell_at_s"] == pytest.approx(time[7]) and r["train_fell_at_s"] is None
    assert r["common_steps"] == 7 and r["truncated"]
    assert r["metrics"]["base_mean_pos_error"] == pytest.approx(0.01)
    assert r["metrics"]["base_mean_ori_error"] == pytest.approx(0.1)
    assert r["travel"] == {"train": None, "eval": None}  # the reference stays in place
    glide = BaseTrajectory(pos + np.linspace(0, 1.2, T)[:, None] * [1, 0, 0], quat, ref.lin_vel, ref.ang_vel)
    half = BaseTrajectory(pos + np.linspace(0, 0.6, T)[:, None] * [1, 0, 0], quat, ref.lin_vel, ref.ang_vel)
    r = S.score_run(half, train, glide, time, cfg)  # over the 12 frames the reference goes 1.2 m
    assert r["travel"]["train"] == pytest.approx(0.5) and r["travel"]["eval"] == pytest.approx(0.0)

    def rolled(angle: float) -> BaseTrajectory:
        q = np.tile([np.cos(angle / 2), np.sin(angle / 2), 0.0, 0.0], (T, 1))
        return BaseTrajectory(pos, q, ref.lin_vel, ref.ang_vel)

    # |g_z - g_z,ref| = 1 - cos(roll): 0.64 at 1.2 rad (kept), 1.03 at 1.6 rad (fell)
    assert S.fall_index(rolled(1.2), ref, 0.25, 0.8) is None
    assert S.fall_index(rolled(1.6), ref, 0.25, 0.8) == 0


def test_bad_inputs_give_clear_errors(trained, tmp_path, capsys):
    d, ck, clip_path = trained
    assert S.main(["--checkpoint", str(tmp_path / "missing.pt")]) == 2
    assert "checkpoint not found" in capsys.readouterr().err
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(S.Sim2SimError, match="bad.pt cannot be read"):
        S.evaluate(bad, S.Sim2SimCfg(runs=1))
    other = make_rising_clip(tmp_path / "other.npz")
    with pytest.raises(S.Sim2SimError, match="clip mismatch: --motion .*other.npz.* --allow-other-motion"):
        S.load_inputs(ck, other)
    assert S.load_inputs(ck, clip_path)[3] is True  # the training clip by path is fine
    with pytest.raises(S.Sim2SimError, match="nope.npz.* cannot be loaded"):
        S.load_inputs(ck, str(tmp_path / "nope.npz"))
    clip = load_clip(clip_path)
    meta = {"joint_names": list(C.JOINT_NAMES)[::-1]}
    with pytest.raises(S.Sim2SimError, match="clip 'sway': joint_names"):
        S.check_clip(clip, meta, "sway")
    with pytest.raises(S.Sim2SimError, match="--steps 200 runs past the clip .148 policy steps"):
        S.clip_steps(2.98, 0.02, 200)
    with pytest.raises(S.Sim2SimError, match="--runs must be"):
        S.Sim2SimCfg(runs=0).validate()
    assert dataclasses.replace(S.Sim2SimCfg(), shifts=NOMINAL).shifts.active is False


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--shift", "engin"], "unknown shift 'engin'"),
        (["--shift", "rate", "--controller-hz", "500"], "--controller-hz 500.0 contradicts it"),
        (["--shift", "robot", "model", "--model", "mujoco"], "--model mujoco contradicts it"),
        (["--shift", "model", "--no-perturb"], "it contradicts --shift model"),
        (["--shift", "model"], "--shift model gives the controller the nominal robot's model"),
        (["--runs", "0"], "--runs must be an int >= 1, got 0"),
    ],
)
def test_bad_shift_options_exit_2_naming_the_value(trained, capsys, argv, message):
    _, ck, _ = trained
    assert S.main(["--checkpoint", str(ck), *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("sim2sim: error: ") and message in err and err.count("\n") == 1


def test_a_failed_report_write_leaves_no_temporary_file(tmp_path):
    """The JSON report goes to ``<path>.tmp`` then onto ``<path>``: when that fails (the path is a
    folder) the temporary file is removed and the folder is untouched."""
    from hybridmimic_rl.eval.report import atomic_write_json

    (tmp_path / "res").mkdir()
    with pytest.raises(IsADirectoryError):
        atomic_write_json(tmp_path / "res", {"a": 1})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"] and not any((tmp_path / "res").iterdir())
    atomic_write_json(tmp_path / "ok.json", {"a": 1})
    assert json.loads((tmp_path / "ok.json").read_text()) == {"a": 1}
    assert not (tmp_path / "ok.json.tmp").exists()
