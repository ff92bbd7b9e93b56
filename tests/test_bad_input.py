"""The project's bad-input table (issues 20, 26): every bad input to a command line, one row per
case, fed through the real CLI (a subprocess) of train.py, play.py, export.py, the motion tools,
the evaluation tools (``eval.sim2sim``, its ``--table``, ``eval.track``, ``scripts/plot_results.py``)
and ``python -m tasks``.

Every row must give: exit code 2, exactly one line on stderr naming the problem, no traceback,
no ``weights_only=False`` advice, and nothing written (the test folder's file list is unchanged:
no run folder, recording, export folder or temporary file; a crafted pickle's code never ran).
Below the table: faults during training (a NaN world, SIGKILL) and the run naming.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from bad_inputs import (
    ABOVE_PHYSICS,
    BEYONDMIMIC,
    NOT_VARIANT,
    OTHER_CLIP,
    ROOT,
    RTC_54,
    TASKS,
    Builder,
    Ctx,
    bvh,
    copied_ckpt,
    crafted,
    cut_ckpt,
    cut_clip,
    edited_clip,
    empty_folder,
    export,
    folder,
    foreign_ckpt,
    frame_time,
    good_ckpt,
    imp,
    importer,
    mismatched_ckpt,
    missing,
    nan_at,
    on_file,
    parent_of,
    play,
    play_motion,
    plot,
    ret,
    retarget,
    run_folder,
    set_ckpt,
    shift_channel,
    sim2sim,
    table,
    text_file,
    track,
    train,
    under,
    with_env,
)
from support import train_tiny

RATE = "must be a frame rate between 1 and 1000 Hz"
NOT_OURS = "holds objects other than tensors and plain data"
REFUSED = "it is not a checkpoint of this project and was not loaded"
CRAFTED = f"{NOT_OURS} (posix.system): {REFUSED}"  # the pickled os.system is named, never called
HZ = "--controller-hz must be a finite number"
META = "actor weights have hidden layers [32, 32] but its own config (agent_cfg.actor.hidden_dims) says [64"
# (case id, command line built in the test's folder, text the one stderr line must contain)
CASES: list[tuple[str, Builder, str]] = [
    # issue item 1: train.py after option parsing
    ("train-clip-truncated", train(clip=cut_clip), "env.command.motion: /"),
    ("train-clip-nan", train(clip=edited_clip("joint_pos", nan_at)), "'joint_pos' has a non-finite value"),
    ("train-clip-fps-zero", train(clip=edited_clip("fps", lambda a: a * 0)), "'fps' must be one finite"),
    ("train-clip-missing", train(clip=missing("none.npz")), "none.npz' is neither a built-in motion"),
    ("train-clip-bad-csv", train(clip=text_file("m.csv", "a,b\n1,2\n")), "line 1 has 2 columns, expected 30"),
    ("train-resume-truncated", train(resume=cut_ckpt), "cut.pt cannot be read (truncated, corrupt"),
    ("train-resume-foreign", train(resume=foreign_ckpt), "(not a hybridmimic-rl training checkpoint)"),
    ("train-resume-other-variant", train(resume=good_ckpt, task="T1-Walk-BeyondMimic"),
     "is for variant 'hybrid' (task 'T1-Walk-Hybrid'), cannot resume/play task 'T1-Walk-BeyondMimic'"),
    ("train-resume-missing", train(resume=missing("none.pt")), "checkpoint not found: "),
    ("train-resume-other-hidden-sizes", train(resume=good_ckpt, actor__hidden_dims="[64,64]"),
     "the checkpoint's actor.hidden_dims are [32, 32], this run's config has [64, 64]"),
    ("train-resume-other-obs-layout", train(resume=good_ckpt, env__observations__history="2"),
     "does not fit this actor network (other observation layout or network)"),
    ("train-resume-weights-not-metadata", train(resume=mismatched_ckpt), META),
    ("train-resume-other-action-base", train(resume=good_ckpt, env__actions__joint_pos_base="default"),
     "trained with env.actions.joint_pos_base=reference, this run's config has default; pass "
     "env.actions.joint_pos_base=reference to resume it"),
    ("train-resume-other-velocity-base", train(resume=good_ckpt, env__actions__xdot_base="reference"),
     "trained with env.actions.xdot_base=zero, this run's config has reference; pass "
     "env.actions.xdot_base=zero to resume it"),
    ("train-device-gpu", train(device="gpu"), "device='gpu': expected 'cpu', 'cuda' or 'cuda:<index>'"),
    ("train-device-cuda-without-cuda", train(device="cuda"), "device='cuda': torch sees no CUDA device"),
    # item 2
    ("train-save-interval-zero", train(save_interval="0"), "save_interval=0: must be a positive number"),
    ("train-max-iterations-negative", train(max_iterations="-1"), "max_iterations=-1: must be a positive"),
    ("train-steps-per-env-zero", train(num_steps_per_env="0"), "num_steps_per_env=0: must be a positive"),
    # item 4
    ("play-weights-not-metadata", play(mismatched_ckpt), META),
    ("play-motion-truncated", play_motion(cut_clip), "--motion: /"),
    ("play-checkpoint-truncated", play(cut_ckpt), "cut.pt cannot be read"),
    ("play-checkpoint-missing", play(missing("none.pt")), "checkpoint not found"),
    ("play-other-variant-task", play(good_ckpt, "--task", "T1-Walk-BeyondMimic-Play"), "variant 'hybrid'"),
    ("play-steps-zero", play(good_ckpt, "--steps", "0"), "argument --steps: must be a positive number"),
    ("play-unknown-option", play(good_ckpt, "--stpes", "3"), "unrecognized arguments: --stpes 3"),
    ("export-weights-not-metadata", export(mismatched_ckpt), META),
    ("export-checkpoint-truncated", export(cut_ckpt), "cut.pt cannot be read"),
    ("export-checkpoint-foreign", export(foreign_ckpt), "lacks ['actor_state_dict'"),
    # item 6: a crafted pickle is refused without running it and without torch's advice
    ("train-resume-crafted-pickle", train(resume=crafted(False)), CRAFTED),
    ("train-resume-crafted-legacy-pickle", train(resume=crafted(True)), CRAFTED),
    ("play-crafted-pickle", play(crafted(False)), CRAFTED),
    ("export-crafted-pickle", export(crafted(False)), CRAFTED),
    ("train-resume-not-a-torch-file", train(resume=text_file("x.pt", "hello")), "is not a PyTorch file"),
    # items 3, 5 and 7: the motion tools
    ("retarget-fps-zero", ret(retarget("--fps", "0")), f"argument --fps: {RATE}"),
    ("retarget-fps-negative", ret(retarget("--fps", "-50")), f"argument --fps: {RATE}"),
    ("retarget-fps-nan", ret(retarget("--fps", "nan")), f"argument --fps: {RATE}"),
    ("retarget-fps-absurd-high", ret(retarget("--fps", "1e9")), "between 1 and 1000 Hz, got 1e9"),
    ("retarget-fps-absurd-low", ret(retarget("--fps", "1e-9")), "between 1 and 1000 Hz, got 1e-9"),
    ("retarget-fps-text", ret(retarget("--fps", "fast")), "argument --fps: must be a number"),
    ("retarget-time-scale", ret(retarget("--time-scale", "slow")), "argument --time-scale"),
    ("retarget-trim-outside", ret(retarget("--start", "5")), "trim window start=5 s"),
    ("retarget-trim-nan", ret(retarget("--end", "nan")), "trim window"),
    ("retarget-unknown-option", ret(retarget("--fsp", "50")), "unrecognized arguments: --fsp"),
    ("retarget-missing-file", ret(on_file(missing("none.bvh"))), "BVH file not found"),
    ("retarget-not-bvh", ret(on_file(text_file("notes.bvh", "not a motion file\n"))),
     "notes.bvh:1: expected 'HIERARCHY'"),
    ("retarget-missing-joint", ret(bvh("no_toe.bvh", lambda ls: [x.replace("LeftToeB", "T") for x in ls])),
     "skeleton lacks joint(s) 'LeftToeBase'"),
    ("retarget-off-ground", ret(bvh("air.bvh", lambda ls: shift_channel(ls, 1, 200.0))),  # Yposition +11 m
     "actor off the ground"),
    ("retarget-upside-down", ret(bvh("flip.bvh", lambda ls: shift_channel(ls, 3, 180.0))),  # Y up -> down
     "actor upside down"),
    ("retarget-frame-time-tiny", ret(frame_time("1e-9")), "Frame Time 1e-09 s is 1e+09 fps"),
    ("retarget-frame-time-huge", ret(frame_time("1000")), "Frame Time 1000 s is 0.001 fps"),
    ("retarget-frame-time-zero", ret(frame_time("0")), "Frame Time must be > 0"),
    ("retarget-empty-folder", ret(empty_folder), "no .bvh files in this folder"),
    ("import-fps-out-absurd", imp(importer("--fps-out", "1e9")), f"argument --fps-out: {RATE}"),
    ("import-fps-absurd-low", imp(importer("--fps", "1e-9")), f"argument --fps: {RATE}"),
    ("import-fps-zero", imp(importer("--fps", "0")), f"argument --fps: {RATE}"),
    ("import-fps-nan", imp(importer("--fps", "nan")), f"argument --fps: {RATE}"),
    ("import-fps-out-negative", imp(importer("--fps-out", "-50")), "argument --fps-out"),
    ("import-contact-height-nan", imp(importer("--contact-height", "nan")), "argument --contact-height"),
    ("import-missing-file", imp(on_file(missing("none.csv"))), "motion file not found"),
    ("import-truncated-npz", imp(on_file(cut_clip)), "not a readable npz file"),
    # issue 26: the evaluation tools, every check before a rollout
    ("sim2sim-weights-not-variant", sim2sim(ckpt=RTC_54), NOT_VARIANT),
    ("sim2sim-weights-not-metadata", sim2sim(ckpt=mismatched_ckpt), META),
    ("sim2sim-checkpoint-truncated", sim2sim(ckpt=cut_ckpt), "cut.pt cannot be read"),
    ("sim2sim-checkpoint-missing", sim2sim(ckpt=missing("none.pt")), "checkpoint not found"),
    ("sim2sim-crafted-pickle", sim2sim(ckpt=crafted(False)), CRAFTED),
    ("sim2sim-out-is-a-folder", sim2sim("--out", folder("res")), "res: is a folder; give a file name"),
    ("sim2sim-out-under-a-file", sim2sim("--out", under(text_file("f", "x"), "r.json")), "f is a file, not"),
    ("sim2sim-export-dir-is-a-file", sim2sim("--export-dir", text_file("e", "x")), "e: is a file, not a"),
    ("sim2sim-out-dir-without-table", sim2sim("--out-dir", "x"), "--out-dir is for --table"),
    ("sim2sim-seed-negative", sim2sim("--seed", "-1"), "--seed must be an int >= 0 (numpy seeds), got -1"),
    ("sim2sim-friction-inf", sim2sim("--friction", "1", "inf"), "--friction LO HI must be finite with 0 <"),
    ("sim2sim-friction-without-base", sim2sim("--shift", "engine", "--friction", "0.5", "1"),
     "--friction sets a range of the base shift, which this evaluation does not run (shifts: engine)"),
    ("sim2sim-mass-scale-one", sim2sim("--mass-scale", "1"), "--mass-scale must be in [0, 1)"),
    ("sim2sim-controller-hz-nan", sim2sim("--controller-hz", "nan"), f"{HZ} > 0, got nan"),
    ("sim2sim-controller-hz-above-physics", sim2sim("--controller-hz", "600"), f"{ABOVE_PHYSICS} 500 Hz"),
    ("sim2sim-controller-hz-above-engine-physics", sim2sim("--shift", "engine", "--controller-hz", "1500"),
     f"{ABOVE_PHYSICS} 1000 Hz"),
    ("sim2sim-controller-hz-beyondmimic", sim2sim("--controller-hz", "350", ckpt=BEYONDMIMIC),
     "--controller-hz set the centroidal controller, but "),
    ("sim2sim-steps-past-clip", sim2sim("--steps", "1000"), "--steps 1000 runs past the clip (148 policy"),
    ("sim2sim-steps-zero", sim2sim("--steps", "0"), "--steps must be an int >= 1, got 0"),
    ("sim2sim-runs-zero", sim2sim("--runs", "0"), "--runs must be an int >= 1, got 0"),
    ("sim2sim-motion-truncated", sim2sim("--motion", cut_clip), "cannot be loaded"),
    ("sim2sim-motion-other-clip", sim2sim("--motion", OTHER_CLIP), "clip mismatch: --motion"),
    ("sim2sim-device-gpu", sim2sim("--device", "gpu"), "--device='gpu': expected 'cpu', 'cuda'"),
    ("sim2sim-import-missing", sim2sim("--import", "no_such_tasks_module"), "cannot import 'no_such_tasks"),
    # a motion-set checkpoint (no --motion: every clip planned): only a clip's own problem names
    # the clip; an option, the device or the export folder is the evaluation's, with no clip prefix
    ("sim2sim-set-device-gpu", sim2sim("--device", "gpu", ckpt=set_ckpt()),
     "sim2sim: error: --device='gpu': expected 'cpu', 'cuda'"),
    ("sim2sim-set-controller-hz-above-physics", sim2sim("--controller-hz", "600", ckpt=set_ckpt()),
     f"sim2sim: error: --controller-hz 600: {ABOVE_PHYSICS} 500 Hz"),
    ("sim2sim-set-export-dir-is-a-file", sim2sim("--export-dir", text_file("e", "x"), ckpt=set_ckpt()),
     "sim2sim: error: --export-dir "),
    ("sim2sim-set-steps-past-clip", sim2sim("--steps", "1000", ckpt=set_ckpt()),
     "sim2sim: error: clip 'a' of the set 'pair': --steps 1000 runs past the clip (148 policy"),
    ("sim2sim-set-clip-truncated", sim2sim(ckpt=set_ckpt(cut_clip)),  # named once, by the loader
     "sim2sim: error: clip 'cut' of the set 'pair' cannot be loaded: "),
    ("sim2sim-clip-folder-missing", with_env(sim2sim(), HYBRIDMIMIC_CLIPS="/no/such/clips"),
     "$HYBRIDMIMIC_CLIPS: clip folder '/no/such/clips' is not a directory"),
    ("table-duplicate-cell", table("--out-dir", "t", ckpts=(good_ckpt, copied_ckpt("again.pt"))),
     "are both task 'sway' x variant 'hybrid'"),
    ("table-without-out-dir", table(), "--table needs --out-dir"),
    ("table-out-dir-is-a-file", table("--out-dir", text_file("t", "x")), "t: is a file, not a folder"),
    ("table-figure-is-a-folder", table("--out-dir", parent_of(folder("t/fig5_sway.png"))),
     "fig5_sway.png exists and is not a file"),
    ("table-weights-not-variant", table("--out-dir", "t", ckpts=(good_ckpt, RTC_54)), NOT_VARIANT),
    ("track-weights-not-variant", track(ckpt=RTC_54), NOT_VARIANT),
    ("track-checkpoint-truncated", track(ckpt=cut_ckpt), "cut.pt cannot be read"),
    ("track-episodes-zero", track("--episodes", "0"), "--episodes must be an int >= 1, got 0"),
    ("track-episodes-text", track("--episodes", "all"), "argument --episodes: invalid int value: 'all'"),
    ("track-out-is-a-folder", track("--out", folder("res")), "res: is a folder; give a file name"),
    ("track-env-unknown-field", track("--env", "terminations.anchor_heigth=1"), "anchor_heigth"),
    ("plot-nothing", plot(), "give run folders and/or --track reports"),
    ("plot-run-missing", plot(missing("none")), "run.json not found"),
    ("plot-run-json-broken", plot(run_folder(run_json="{oops")), "run.json / metrics.csv cannot be read"),
    ("plot-metrics-text", plot(run_folder(cell="fast")), "could not convert string to float: 'fast'"),
    ("plot-metrics-no-x-columns", plot(run_folder(header=("iteration", "falls_per_1k_steps"))),
     "lacks the columns ['chunk', 'env_steps', 'wall_s']"),
    ("plot-smooth-zero", plot(run_folder(), "--smooth", "0"), "--smooth must be an int >= 1, got 0"),
    ("plot-smooth-past-run", plot(run_folder(), "--smooth", "50"), "the longest run has 6 iterations"),
    ("plot-time-to-bad", plot(run_folder(), "--time-to", "falls<<2"), "expected COLUMN>VALUE or COLUMN<"),
    ("plot-time-to-inf", plot(run_folder(), "--time-to", "falls_per_1k_steps<1e999"), "with a finite number"),
    ("plot-time-to-unknown", plot(run_folder(), "--time-to", "nope>1"), "no run has column 'nope'"),
    ("plot-out-is-a-file", plot(run_folder(), "--out", text_file("o", "x")), "o: is a file, not a folder"),
    ("plot-png-is-a-folder", plot(run_folder(), "--out", parent_of(folder("o/curves_wall.png"))),
     "curves_wall.png exists and is not a file"),
    ("plot-track-not-a-report", plot("--track", text_file("r.json", "[]")), "not a track report"),
    ("tasks-clip-folder-missing", with_env(lambda tmp, ctx: TASKS, HYBRIDMIMIC_CLIPS="/no/such/clips"),
     "python -m tasks: error: $HYBRIDMIMIC_CLIPS: clip folder '/no/such/clips' is not a directory"),
    ("tasks-import-missing", lambda tmp, ctx: [*TASKS, "--import", "no_such_tasks_module"], "cannot import"),
]


@pytest.fixture(scope="module")
def ctx(tmp_path_factory, sway_clip_path) -> Ctx:
    d = tmp_path_factory.mktemp("tiny")
    return Ctx(Path(sway_clip_path), Path(train_tiny(d, sway_clip_path).last_saved))


def _listing(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


def cli_env() -> dict[str, str]:
    """The subprocess environment: this checkout first on the path, no CUDA device visible."""
    return {**os.environ, "PYTHONPATH": str(ROOT), "CUDA_VISIBLE_DEVICES": ""}


@pytest.mark.parametrize(("build", "expected"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_one_line_exit_2_nothing_written(tmp_path, ctx, build, expected):
    built = build(tmp_path, ctx)
    args, env = built if isinstance(built, tuple) else (built, {})
    before = _listing(tmp_path)
    r = subprocess.run([sys.executable, *args], cwd=tmp_path, env={**cli_env(), **env}, capture_output=True,
                       text=True, timeout=300)  # fmt: skip
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2, (r.returncode, r.stdout[-2000:], r.stderr)
    assert len(lines) == 1 and "Traceback" not in r.stderr + r.stdout, r.stderr
    assert expected in lines[0], lines[0]
    assert "weights_only" not in lines[0], lines[0]
    assert not (tmp_path / "MARKER").exists()  # a crafted pickle's code never ran
    assert _listing(tmp_path) == before  # nothing written: no run folder, output, or temporary file


def test_a_failed_export_write_leaves_no_half_made_folder(tmp_path, ctx, monkeypatch):
    """An ONNX write that fails midway (after its temporary file exists) leaves no output folder."""
    from hybridmimic_rl.rl import export as X

    def write_then_fail(actor, obs_dim, path: Path, meta) -> None:
        path.with_name(path.name + ".tmp").write_bytes(b"half")
        raise OSError("disk full")

    monkeypatch.setattr(X, "export_onnx", write_then_fail)
    ckpt = good_ckpt(tmp_path, ctx)
    before = _listing(tmp_path)
    with pytest.raises(OSError, match="disk full"):
        X.export_checkpoint(ckpt, tmp_path / "a" / "b")
    assert _listing(tmp_path) == before


def test_a_partial_checkpoint_write_is_removed_on_the_next_start_and_resume(tmp_path, ctx, capsys):
    """A run killed inside a checkpoint write leaves ``model_<N>.pt.tmp`` (the complete file only
    appears by ``os.replace``). The next training start in that folder and a resume from a
    checkpoint of that folder remove it, one line each naming it; complete checkpoints stay.
    rsl-rl's "Resolved observation sets" block stays out of the progress display."""
    from support import tiny_args

    from hybridmimic_rl.rl.train_cli import build_setup, run_training

    old = tmp_path / "old_run"
    old.mkdir()
    ckpt = Path(shutil.copy(ctx.ckpt, old / "model_2.pt"))
    (old / "model_3.pt.tmp").write_bytes(ctx.ckpt.read_bytes()[:5000])  # the killed write
    setup = build_setup(tiny_args(str(ctx.clip), tmp_path / "logs", iters=1, extra=(f"resume={ckpt}",)),
                        cuda=False)  # fmt: skip
    run_training(setup, log_dir=tmp_path / "resumed")
    out = capsys.readouterr().out
    assert sorted(p.name for p in old.iterdir()) == ["model_2.pt"]
    assert out.count("[train] removed") == 1 and f"removed {old / 'model_3.pt.tmp'}: a partial" in out
    assert "Resolved observation sets" not in out and "[train] it     3/3" in out
    reused = tmp_path / "resumed"  # a start in a run folder that holds a partial write
    (reused / "model_9.pt.tmp").write_bytes(b"half")
    setup = build_setup(tiny_args(str(ctx.clip), tmp_path / "logs", iters=1), cuda=False)
    run_training(setup, log_dir=reused)
    out = capsys.readouterr().out
    assert not (reused / "model_9.pt.tmp").exists() and f"removed {reused / 'model_9.pt.tmp'}" in out
    assert (reused / "model_3.pt").is_file() and (reused / "model_1.pt").is_file()
    setup = build_setup(tiny_args(str(ctx.clip), tmp_path / "logs", iters=1, extra=("print_block=true",)),
                        cuda=False)  # fmt: skip
    run_training(setup, log_dir=tmp_path / "verbose")
    assert "Resolved observation sets" in capsys.readouterr().out  # print_block: rsl-rl's own output
