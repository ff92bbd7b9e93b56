"""The project's bad-input table (issue 20): every bad input to a command line, one row per case,
fed through the real CLI (a subprocess) of train.py, play.py, export.py and the motion tools.

Every row must give: exit code 2, exactly one line on stderr naming the problem, no traceback,
no ``weights_only=False`` advice, and nothing written (the test folder's file list is unchanged:
no run folder, recording, export folder or temporary file; a crafted pickle's code never ran).
Below the table: faults during training (a NaN world, SIGKILL) and the run naming.
"""

from __future__ import annotations

import os
import pickle
import shutil
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import torch
from support import tiny_args, train_tiny

from robots.t1.constants import DEFAULT_QPOS

ROOT = Path(__file__).resolve().parents[1]
# a CMU running clip kept in the repository (83 frames; data/mocap/cmu/README.md), so the table
# needs nothing outside the checkout
RUN = ROOT / "data" / "mocap" / "cmu" / "38_03_excerpt.bvh"
RETARGET = ["-m", "hybridmimic_rl.motion.retarget_cli"]
IMPORTER = ["-m", "hybridmimic_rl.motion.importers_cli"]
TRAIN, PLAY, EXPORT = [str(ROOT / "train.py")], [str(ROOT / "play.py")], [str(ROOT / "export.py")]


@dataclass(frozen=True)
class Ctx:
    """What the rows build on: the sway clip and a tiny trained checkpoint (made once per module)."""

    clip: Path
    ckpt: Path


Maker = Callable[[Path, Ctx], str]  # writes a (bad) input file into the test folder, returns its path
Builder = Callable[[Path, Ctx], list[str]]  # the command line after ``python``


def _in(tmp: Path, name: str) -> Path:
    (tmp / "in").mkdir(exist_ok=True)
    return tmp / "in" / name


# ---------------------------------------------------------------- motion tool inputs


def _bvh(tmp: Path, name: str, edit: Callable[[list[str]], list[str]]) -> Path:
    out = _in(tmp, name)
    out.write_text("\n".join(edit(RUN.read_text().splitlines())) + "\n")
    return out


def _shift_channel(lines: list[str], channel: int, delta: float) -> list[str]:
    """Add ``delta`` to one root channel of every action frame (frame 0, the T-pose, kept)."""
    k = next(i for i, line in enumerate(lines) if line.startswith("Frame Time:")) + 1
    rows = [line.split() for line in lines[k + 1 :]]
    return lines[: k + 1] + [" ".join([*v[:channel], f"{float(v[channel]) + delta:.4f}", *v[channel + 1 :]])
                             for v in rows]  # fmt: skip


def bvh(name: str, edit: Callable[[list[str]], list[str]]) -> Builder:
    return lambda tmp, ctx: [str(_bvh(tmp, name, edit)), str(tmp / "out.npz")]


def frame_time(value: str) -> Builder:
    return bvh("ft.bvh", lambda ls: [f"Frame Time: {value}" if x.startswith("Frame Time") else x for x in ls])


def retarget(*extra: str) -> Builder:
    return lambda tmp, ctx: [str(RUN), str(tmp / "out.npz"), *extra]


def text_file(name: str, text: str) -> Maker:
    def make(tmp: Path, ctx: Ctx) -> str:
        _in(tmp, name).write_text(text)
        return str(tmp / "in" / name)

    return make


def empty_folder(tmp: Path, ctx: Ctx) -> list[str]:
    (tmp / "in").mkdir(exist_ok=True)
    return [str(tmp / "in"), str(tmp / "out")]


def importer(*extra: str) -> Builder:
    def build(tmp: Path, ctx: Ctx) -> list[str]:
        q = np.tile(DEFAULT_QPOS, (5, 1))
        rows = np.concatenate([q[:, :3], q[:, 4:7], q[:, 3:4], q[:, 7:]], axis=1)  # quaternion xyzw
        np.savetxt(_in(tmp, "m.csv"), rows, delimiter=",", fmt="%.6f")
        return [str(tmp / "in" / "m.csv"), str(tmp / "out.npz"), *extra]

    return build


def on_file(make: Maker) -> Builder:
    return lambda tmp, ctx: [make(tmp, ctx), str(tmp / "out.npz")]


# ---------------------------------------------------------------- clips and checkpoints


def cut_clip(tmp: Path, ctx: Ctx) -> str:
    _in(tmp, "cut.npz").write_bytes(ctx.clip.read_bytes()[:2000])
    return str(tmp / "in" / "cut.npz")


def edited_clip(field: str, edit: Callable[[np.ndarray], np.ndarray]) -> Maker:
    def make(tmp: Path, ctx: Ctx) -> str:
        data = dict(np.load(ctx.clip))
        data[field] = edit(data[field].copy())
        np.savez(_in(tmp, f"{field}.npz"), **data)
        return str(tmp / "in" / f"{field}.npz")

    return make


def _nan_at(a: np.ndarray) -> np.ndarray:
    a[5, 3] = np.nan
    return a


def missing(name: str) -> Maker:
    return lambda tmp, ctx: str(tmp / name)


def good_ckpt(tmp: Path, ctx: Ctx) -> str:
    return str(shutil.copy(ctx.ckpt, _in(tmp, "model_2.pt")))  # outputs would land next to the copy


def cut_ckpt(tmp: Path, ctx: Ctx) -> str:
    _in(tmp, "cut.pt").write_bytes(ctx.ckpt.read_bytes()[:1000])
    return str(tmp / "in" / "cut.pt")


def foreign_ckpt(tmp: Path, ctx: Ctx) -> str:
    torch.save({"model": torch.zeros(2)}, _in(tmp, "foreign.pt"))
    return str(tmp / "in" / "foreign.pt")


def mismatched_ckpt(tmp: Path, ctx: Ctx) -> str:
    """Our checkpoint whose metadata names other hidden sizes than its weights have."""
    ck = torch.load(ctx.ckpt, weights_only=True)
    ck["infos"]["agent_cfg"]["actor"]["hidden_dims"] = [64, 64]
    torch.save(ck, _in(tmp, "mismatch.pt"))
    return str(tmp / "in" / "mismatch.pt")


class _RunsCode:
    """Unpickling this runs a shell command (writes a marker file into the test folder)."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return os.system, (f"touch {self.marker}",)


def crafted(legacy: bool) -> Maker:
    """A checkpoint-looking file with a pickled object whose loading would execute code."""

    def make(tmp: Path, ctx: Ctx) -> str:
        path = _in(tmp, "crafted.pkl" if legacy else "crafted.pt")
        obj = {"actor_state_dict": _RunsCode(tmp / "MARKER"), "iter": 1}
        if legacy:
            path.write_bytes(pickle.dumps(obj, protocol=2))
        else:
            torch.save(obj, path)
        return str(path)

    return make


def train(clip: Maker | None = None, resume: Maker | None = None, **keys: str) -> Builder:
    """train.py with the tiny config; ``keys``: more ``key=value`` (``__`` for ``.``), replacing."""

    def build(tmp: Path, ctx: Ctx) -> list[str]:
        args = dict(a.split("=", 1) for a in tiny_args(str(ctx.clip), tmp / "logs"))
        if clip is not None:
            args["env.command.motion"] = clip(tmp, ctx)
        if resume is not None:
            args["resume"] = resume(tmp, ctx)
        args.update({k.replace("__", "."): v for k, v in keys.items()})
        return [*TRAIN, *(f"{k}={v}" for k, v in args.items())]

    return build


def play(ckpt: Maker, *extra: str) -> Builder:
    return lambda tmp, ctx: [*PLAY, "--checkpoint", ckpt(tmp, ctx), "--steps", "2", *extra]


def play_motion(clip: Maker) -> Builder:
    return lambda tmp, ctx: [*play(good_ckpt)(tmp, ctx), "--motion", clip(tmp, ctx)]


def export(ckpt: Maker) -> Builder:
    return lambda tmp, ctx: [*EXPORT, "--checkpoint", ckpt(tmp, ctx)]


def ret(build: Builder) -> Builder:
    """``python -m hybridmimic_rl.motion.retarget_cli ...``"""
    return lambda tmp, ctx: [*RETARGET, *build(tmp, ctx)]


def imp(build: Builder) -> Builder:
    """``python -m hybridmimic_rl.motion.importers_cli ...``"""
    return lambda tmp, ctx: [*IMPORTER, *build(tmp, ctx)]


RATE = "must be a frame rate between 1 and 1000 Hz"
NOT_OURS = "holds objects other than tensors and plain data"
REFUSED = "it is not a checkpoint of this project and was not loaded"
CRAFTED = f"{NOT_OURS} (posix.system): {REFUSED}"  # the pickled os.system is named, never called
META = "actor weights have hidden layers [32, 32] but its own config (agent_cfg.actor.hidden_dims) says [64"
# (case id, command line built in the test's folder, text the one stderr line must contain)
CASES: list[tuple[str, Builder, str]] = [
    # issue item 1: train.py after option parsing
    ("train-clip-truncated", train(clip=cut_clip), "env.command.motion: /"),
    ("train-clip-nan", train(clip=edited_clip("joint_pos", _nan_at)), "'joint_pos' has a non-finite value"),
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
    ("retarget-off-ground", ret(bvh("air.bvh", lambda ls: _shift_channel(ls, 1, 200.0))),  # Yposition +11 m
     "actor off the ground"),
    ("retarget-upside-down", ret(bvh("flip.bvh", lambda ls: _shift_channel(ls, 3, 180.0))),  # Y up -> down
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
    args = build(tmp_path, ctx)
    before = _listing(tmp_path)
    r = subprocess.run([sys.executable, *args], cwd=tmp_path, env=cli_env(), capture_output=True, text=True,
                       timeout=300)  # fmt: skip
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
