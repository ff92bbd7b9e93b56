"""Motion sets through the tools (issue 25): train.py on a set task and its per-clip log, the
one-clip set against the single-clip task, the per-clip tracking and sim-to-sim tables, clip
sequences for play.py and the deploy loop, and a bad set refused in one line by train.py."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from support import steps_to_clip_end, tiny_args, train_tiny

from hybridmimic_rl.motion import clip_from_trajectory, load_clip, save_clip
from hybridmimic_rl.motion.sequence import concat_clips, segment_at
from hybridmimic_rl.rl.train_cli import build_setup, run_training
from robots.t1 import constants as C

ROOT = Path(__file__).resolve().parents[1]
DT = 0.02
NO_FAIL = [f"terminations.{k}.params.threshold=100" for k in ("anchor_height", "anchor_ori", "ee_height")]


def stand_clip(frames: int, fps: float, amp: float = 0.2, x_speed: float = 0.0, yaw: float = 0.0):
    """A standing clip at ``fps``: waist swaying by ``amp`` rad, the root moving along its heading
    ``yaw`` at ``x_speed`` m/s."""
    t = np.arange(frames) / fps
    jp = np.tile(C.DEFAULT_JOINT_POS, (frames, 1))
    jp[:, C.JOINT_NAMES.index("Waist")] += amp * np.sin(2 * np.pi * t)
    d = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    root = np.array([0.0, 0.0, C.DEFAULT_BASE_HEIGHT]) + x_speed * t[:, None] * d
    quat = np.tile([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)], (frames, 1))
    return clip_from_trajectory(root, quat, jp, fps)


@pytest.fixture(scope="module")
def set_file(tmp_path_factory) -> Path:
    """A 2-clip set file: a 1.2 s clip at 50 Hz and a 0.6 s clip kept at its 25 Hz (weight 2)."""
    d = tmp_path_factory.mktemp("set")
    save_clip(stand_clip(61, 50.0, amp=0.2), d / "long.npz")
    save_clip(stand_clip(16, 25.0, amp=0.1), d / "short.npz")
    (d / "duo.yaml").write_text(
        "name: duo\nclips:\n  - long.npz\n  - motion: short.npz\n    fps: null\n    weight: 2\n"
    )
    return d / "duo.yaml"


@pytest.fixture(scope="module")
def set_run(tmp_path_factory, set_file):
    d = tmp_path_factory.mktemp("set_run")
    return train_tiny(d, str(set_file), iters=2)


def test_set_trains_and_logs_each_clip(set_run):
    from hybridmimic_rl.rl.run_metrics import read_scalars

    rows = set_run.history[-1]["clips"]
    assert [r["clip"] for r in rows] == ["long", "short"]
    assert sum(r["env_steps"] for r in rows) == 2 * 8  # 2 envs x 8 steps of the iteration
    assert sum(r["sampling_prob"] for r in rows) == pytest.approx(1.0, abs=1e-5)
    ck = torch.load(set_run.last_saved, weights_only=True)
    ms = ck["infos"]["env_layout"]["motion_set"]
    assert ms["clips"] == ["long", "short"] and ms["weights"] == pytest.approx([1 / 3, 2 / 3])
    assert ms["durations_s"] == pytest.approx([1.2, 0.6])  # the short clip at its own 25 Hz
    events = next(Path(set_run.logger.log_dir).glob("events.out.tfevents.*"))
    tags = set(read_scalars(events))
    assert {"Clip/long/sampling_prob", "Clip/short/falls_per_1k", "Clip/short/tracking_per_step"} <= tags


def test_one_clip_set_is_the_single_clip_task(tmp_path, sway_clip_path):
    """The same clip as a clip and as a one-clip set file: the same two PPO iterations, number for
    number, and the same weights."""
    (tmp_path / "one.yaml").write_text(f"clips: [{sway_clip_path}]\n")
    a = train_tiny(tmp_path / "a", sway_clip_path, iters=2)
    b = train_tiny(tmp_path / "b", str(tmp_path / "one.yaml"), iters=2)
    drop = ("steps_per_s",)
    ha = [{k: v for k, v in h.items() if k not in drop} for h in a.history]
    hb = [{k: v for k, v in h.items() if k not in drop} for h in b.history]
    assert repr(ha) == repr(hb) and "clips" not in ha[-1]  # repr: exact floats, nan equal to nan
    sa, sb = a.alg.get_policy().state_dict(), b.alg.get_policy().state_dict()
    assert all(torch.equal(sa[k], sb[k]) for k in sa)


def test_track_runs_every_clip_to_its_own_end(set_run):
    """No termination can fire: every episode lasts until its own clip's end from its start phase
    (phases spread over each clip), and the per-clip rows report it."""
    from hybridmimic_rl.eval.track import evaluate

    r = evaluate(set_run.last_saved, 2, "cpu", "mjc", env_overrides=NO_FAIL, log=lambda *_: None)
    rows = {row["clip"]: row for row in r["per_clip"]}
    assert list(rows) == ["long", "short"] and r["clips"] == ["long", "short"]
    ep = r["spread"]["per_episode"]
    assert ep["start_phase_s"] == pytest.approx([0.0, 0.6, 0.0, 0.3])
    durs = [1.2, 1.2, 0.6, 0.6]  # each episode's own clip
    want = [steps_to_clip_end(t0, d) * DT for t0, d in zip(ep["start_phase_s"], durs, strict=True)]
    assert ep["length_s"] == pytest.approx(want) and want[0] == pytest.approx(1.2)
    assert want[2] == pytest.approx(0.6) and want[3] == pytest.approx(0.3)
    for name, dur in (("long", 1.2), ("short", 0.6)):
        assert rows[name]["success_rate"] == 1.0 and rows[name]["duration_s"] == pytest.approx(dur)
        assert rows[name]["episodes"] == 2 and 0.0 <= rows[name]["body_pos_err_m"] < 1.0
    assert r["success_rate"] == 1.0 and r["episodes"] == 2


def test_sim2sim_per_clip_table_and_one_clip_of_the_set(set_run, tmp_path):
    from hybridmimic_rl.eval import per_clip
    from hybridmimic_rl.eval.inputs import Sim2SimError, load_inputs
    from hybridmimic_rl.eval.shifts import ShiftCfg
    from hybridmimic_rl.eval.sim2sim_eval import Sim2SimCfg

    exp = str(tmp_path / "exp")
    cfg = Sim2SimCfg(runs=1, steps=5, device="cpu", export_dir=exp, shifts=ShiftCfg(names=()))
    rep = per_clip.sim2sim_per_clip(set_run.last_saved, cfg, log=lambda *_: None)
    assert [r["clip"] for r in rep["per_clip"]] == ["long", "short"]
    assert all(r["runs"] == 1 and r["scored"] == 1 for r in rep["per_clip"])
    lines = rep["markdown"].splitlines()
    assert len(lines) == 4 and lines[2].startswith("| long | ") and lines[3].startswith("| short | ")
    for name, r in rep["reports"].items():
        assert r["motion"] == name and r["is_training_clip"] is True
    _, clip, name, same = load_inputs(set_run.last_saved, "short")
    assert name == "short" and same is True and clip.fps == 25.0  # loaded as in training
    with pytest.raises(Sim2SimError, match="trained on the motion set 'duo'"):
        load_inputs(set_run.last_saved, None)
    with pytest.raises(Sim2SimError, match="not a clip of the set 'duo'"):
        load_inputs(set_run.last_saved, "walk")


def test_a_set_checkpoint_is_checked_before_any_rollout(set_run, set_file, tmp_path, capsys, monkeypatch):
    """sim2sim without --motion plans every clip of the set before the first rollout: ``--steps``
    past the short clip is one line naming that clip, nothing exported or written; track loads
    every clip of the set before its env: a set with a clip that is gone is one line naming it,
    no env built, no report."""
    from hybridmimic_rl.envs import mimic_env
    from hybridmimic_rl.eval import sim2sim, track

    def no_env(*_args, **_kw):
        raise AssertionError("an env was built before every input was checked")

    monkeypatch.setattr(mimic_env, "MimicEnv", no_env)
    s2s = tmp_path / "s2s"
    exp, out = s2s / "exp", s2s / "report.json"
    args = ["--checkpoint", str(set_run.last_saved), "--runs", "1", "--shift", "none", "--device", "cpu",
            "--steps", "40", "--export-dir", str(exp), "--out", str(out)]  # fmt: skip
    assert sim2sim.main(args) == 2  # 40 steps fit the 1.2 s clip, not the 0.6 s one
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("sim2sim: error: clip 'short' of the set 'duo': --steps 40 runs past"), err
    assert not s2s.exists()
    ck = torch.load(set_run.last_saved, weights_only=True)
    gone = tmp_path / "gone.yaml"
    gone.write_text(f"name: gone\nclips: [{set_file.parent / 'long.npz'}, {tmp_path / 'lost.npz'}]\n")
    ck["infos"]["env_cfg"]["command"]["motion"] = str(gone)
    torch.save(ck, tmp_path / "gone.pt")
    report = tmp_path / "track.json"
    assert track.main(["--checkpoint", str(tmp_path / "gone.pt"), "--episodes", "2", "--device", "cpu",
                       "--out", str(report)]) == 2  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("track: error: ") and "lost" in err[0], err
    assert not report.exists()


# ---------------------------------------------------------------- sequences: play and deploy


def test_sequence_aligns_each_clip_to_the_end_of_the_last():
    """Clip A walks +x at 0.2 m/s for 0.9 s; clip B (at 25 Hz) starts at (5, 3) heading +y and walks
    0.4 m along +y: in the sequence B starts where A ends, turned to A's heading (+x), after 0.2 s
    of blend in which the joints move monotonically from A's last pose to B's first."""
    a, b = stand_clip(46, 50.0, x_speed=0.2), stand_clip(26, 25.0, x_speed=0.4, yaw=np.pi / 2)
    b.body_pos_w[:, :, :2] += [5.0, 3.0]
    seq, segs = concat_clips([a, b], ["a", "b"], blend_s=0.2)
    assert [(s.name, s.blend) for s in segs] == [("a", False), ("a->b", True), ("b", False)]
    assert segs[1].start_s == pytest.approx(0.9) and segs[2].start_s == pytest.approx(1.12)
    assert seq.fps == 50.0 and seq.num_frames == 46 + 10 + 51 and seq.duration == pytest.approx(2.12)
    k = 56  # the first frame of b (1.12 s at 50 Hz)
    np.testing.assert_allclose(seq.root_pos_w[k, :2], [0.18, 0.0], atol=1e-6)
    np.testing.assert_allclose(seq.root_pos_w[-1, :2], [0.58, 0.0], atol=1e-6)  # +0.4 m along A's heading
    np.testing.assert_allclose(seq.root_quat_w[k], [1.0, 0.0, 0.0, 0.0], atol=1e-6)
    waist = C.JOINT_NAMES.index("Waist")
    blend = seq.joint_pos[45 : k + 1, waist]  # A's last frame .. B's first
    assert blend[0] == pytest.approx(0.2 * np.sin(2 * np.pi * 0.9)) and blend[-1] == pytest.approx(0.0)
    assert np.all(np.diff(blend) > 0)  # -0.118 rad up to 0, monotone
    assert segment_at(segs, 0.5).name == "a" and segment_at(segs, 1.0).name == "a->b"
    assert segment_at(segs, 2.0).name == "b"


def test_play_and_deploy_track_a_sequence_of_the_set(set_run, tmp_path):
    from hybridmimic_rl.eval.deploy import DeployCfg, run_deploy
    from hybridmimic_rl.eval.deploy_set import set_reference
    from hybridmimic_rl.rl.export import export_checkpoint, load_metadata
    from hybridmimic_rl.rl.play_cli import main as play_main
    from hybridmimic_rl.rl.play_cli import run_play
    from hybridmimic_rl.viz import rerun_log as V

    out = tmp_path / "seq.rrd"
    res = run_play(str(set_run.last_saved), steps=60, out=str(out), device="cpu", clips="short,long",
                   blend_s=0.2)  # fmt: skip
    names = [n for i, n in enumerate(res["clips"]) if i == 0 or n != res["clips"][i - 1]]
    assert names == ["short", "short->long", "long"]
    # step i ends at phase (i + 1) dt: the blend from 0.6 s, long from 0.6 + 11 / 50 = 0.82 s (the
    # float32 phase may sit a rounding step either side of a boundary)
    assert abs(res["clips"].index("short->long") - 29) <= 1 and abs(res["clips"].index("long") - 40) <= 1
    assert "/clip" in V.recorded_entity_paths(out)
    onnx, meta_path = export_checkpoint(set_run.last_saved, tmp_path / "exp")
    meta = load_metadata(meta_path)
    clip, segs = set_reference(meta, "short,long", blend_s=0.2)
    assert [s.name for s in segs] == ["short", "short->long", "long"]
    assert clip.duration == pytest.approx(0.6 + 0.22 + 1.2)  # short at 25 Hz, resampled to 50 Hz
    one, _ = set_reference(meta, "short")
    np.testing.assert_array_equal(one.joint_pos, load_clip(Path(meta["env_layout"]["motion_set"]["motion"])
                                  .parent / "short.npz").joint_pos)  # fmt: skip
    r = run_deploy(onnx, meta_path, clip, DeployCfg(steps=5))
    assert r.base.pos.shape == (5, 3) and np.isfinite(r.base.pos).all()
    assert play_main(["--checkpoint", str(set_run.last_saved), "--clip", "kick", "--steps", "2",
                      "--out", str(tmp_path / "x.rrd"), "--device", "cpu"]) == 2  # fmt: skip


def test_train_py_refuses_a_bad_set_in_one_line(tmp_path, sway_clip_path):
    """A set with a missing clip, or a clip with NaN: exit 2, one stderr line naming the clip, and
    no run folder."""
    (tmp_path / "gone.yaml").write_text(f"clips: [{sway_clip_path}, {tmp_path / 'gone.npz'}]\n")
    with np.load(sway_clip_path) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["body_pos_w"] = arrays["body_pos_w"].copy()
    arrays["body_pos_w"][7, 2, 1] = np.nan
    np.savez(tmp_path / "nan.npz", **arrays)
    for spec, name in ((tmp_path / "gone.yaml", "gone"), (f"{sway_clip_path},{tmp_path / 'nan.npz'}", "nan")):
        logs = tmp_path / f"logs_{name}"
        env = {**os.environ, "PYTHONPATH": str(ROOT), "CUDA_VISIBLE_DEVICES": ""}
        cmd = [sys.executable, str(ROOT / "train.py"), *tiny_args(str(spec), logs)]
        r = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True)
        assert r.returncode == 2, r.stderr
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("train.py: error: env.command.motion"), lines
        assert f"clip '{name}' (" in lines[0] and "Traceback" not in r.stderr
        assert not logs.exists()


def test_set_task_from_the_registry_builds(tmp_path):
    """T1-Locomotion-Hybrid is a set task: four library clips, the sidestep at 30 Hz, run x2."""
    setup = build_setup(["task=T1-Locomotion-Hybrid", "num_envs=2", "max_iterations=1", "num_steps_per_env=2",
                         "actor.hidden_dims=[16]", "critic.hidden_dims=[16]", f"log_root={tmp_path}"],
                        cuda=False)  # fmt: skip
    assert setup.env_cfg.command.motion == "locomotion"
    runner = run_training(setup, log_dir=tmp_path / "run")
    env = runner.env
    assert env.clip_names == ("walk", "sidestep", "backstep", "run_circle")
    assert env.motion.fps_s == (50.0, 30.0, 50.0, 50.0)
    assert env.sampler.weights == pytest.approx((0.2, 0.2, 0.2, 0.4))
