"""Builders of the bad-input table (tests/test_bad_input.py): each writes its (bad) input into the
test's folder and returns the command line, after ``python``, of the real CLI it feeds."""

from __future__ import annotations

import os
import pickle
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from support import tiny_args

from robots.t1.constants import DEFAULT_QPOS

ROOT = Path(__file__).resolve().parents[1]
# a CMU running clip kept in the repository (83 frames; data/mocap/cmu/README.md), so the table
# needs nothing outside the checkout
RUN = ROOT / "data" / "mocap" / "cmu" / "38_03_excerpt.bvh"
RETARGET = ["-m", "hybridmimic_rl.motion.retarget_cli"]
IMPORTER = ["-m", "hybridmimic_rl.motion.importers_cli"]
TRAIN, PLAY, EXPORT = [str(ROOT / "train.py")], [str(ROOT / "play.py")], [str(ROOT / "export.py")]
SIM2SIM, TRACK = ["-m", "hybridmimic_rl.eval.sim2sim"], ["-m", "hybridmimic_rl.eval.track"]
PLOT, TASKS = [str(ROOT / "scripts" / "plot_results.py")], ["-m", "tasks"]


@dataclass(frozen=True)
class Ctx:
    """What the rows build on: the sway clip and a tiny trained checkpoint (made once per module)."""

    clip: Path
    ckpt: Path


Maker = Callable[[Path, Ctx], str]  # writes a (bad) input file into the test folder, returns its path
# the command line after ``python``, or (command line, extra environment variables)
Builder = Callable[[Path, Ctx], "list[str] | tuple[list[str], dict[str, str]]"]


def _in(tmp: Path, name: str) -> Path:
    (tmp / "in").mkdir(exist_ok=True)
    return tmp / "in" / name


# ---------------------------------------------------------------- motion tool inputs


def _bvh(tmp: Path, name: str, edit: Callable[[list[str]], list[str]]) -> Path:
    out = _in(tmp, name)
    out.write_text("\n".join(edit(RUN.read_text().splitlines())) + "\n")
    return out


def shift_channel(lines: list[str], channel: int, delta: float) -> list[str]:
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


def nan_at(a: np.ndarray) -> np.ndarray:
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


def set_ckpt(second: Maker | None = None) -> Maker:
    """The tiny checkpoint relabelled as trained on the motion set ``pair`` (``in/pair/pair.yaml``):
    the sway clip as clip ``a``, then the sway clip again as ``b`` or what ``second`` makes (a bad
    clip, named by its file)."""

    def make(tmp: Path, ctx: Ctx) -> str:
        d = _in(tmp, "pair")
        d.mkdir(exist_ok=True)
        a = shutil.copy(ctx.clip, d / "a.npz")
        b = second(tmp, ctx) if second is not None else shutil.copy(ctx.clip, d / "b.npz")
        (d / "pair.yaml").write_text(f"name: pair\nclips: [{a}, {b}]\n")
        ck = torch.load(ctx.ckpt, weights_only=True)
        ck["infos"]["env_cfg"]["command"]["motion"] = str(d / "pair.yaml")
        torch.save(ck, _in(tmp, "set.pt"))
        return str(tmp / "in" / "set.pt")

    return make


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


# ---------------------------------------------------------------- evaluation tool inputs


Arg = str | Maker  # a literal argument, or one made in the test folder


def _args(tmp: Path, ctx: Ctx, extra: tuple[Arg, ...]) -> list[str]:
    return [e if isinstance(e, str) else e(tmp, ctx) for e in extra]


def folder(rel: str) -> Maker:
    """An existing (empty) folder ``in/<rel>``."""

    def make(tmp: Path, ctx: Ctx) -> str:
        (tmp / "in" / rel).mkdir(parents=True, exist_ok=True)
        return str(tmp / "in" / rel)

    return make


def under(make: Maker, rel: str) -> Maker:
    """The path ``<what make made>/<rel>`` (nothing made there)."""
    return lambda tmp, ctx: str(Path(make(tmp, ctx)) / rel)


def parent_of(make: Maker) -> Maker:
    """The folder holding what ``make`` made."""
    return lambda tmp, ctx: str(Path(make(tmp, ctx)).parent)


def copied_ckpt(name: str) -> Maker:
    return lambda tmp, ctx: str(shutil.copy(ctx.ckpt, _in(tmp, name)))


def relabelled_ckpt(variant: str, task: str, cut: bool) -> Maker:
    """The tiny Hybrid checkpoint named ``variant``; ``cut``: its actor's outputs cut to that
    variant's action terms (a valid checkpoint of it), else left at Hybrid's 54 (its weights do not
    match its variant)."""

    def make(tmp: Path, ctx: Ctx) -> str:
        from hybridmimic_rl.envs.actions import action_slices, action_terms

        ck = torch.load(ctx.ckpt, weights_only=True)
        ck["infos"]["variant"], ck["infos"]["task_id"] = variant, task
        if cut:
            src = action_slices("hybrid")
            rows = torch.cat([torch.arange(src[n].start, src[n].stop) for n, _ in action_terms(variant)])
            sd = ck["actor_state_dict"]
            for key in ("mlp.4.weight", "mlp.4.bias", "distribution.std_param"):
                sd[key] = sd[key][rows].clone()
        torch.save(ck, _in(tmp, f"{variant}.pt"))
        return str(tmp / "in" / f"{variant}.pt")

    return make


def sim2sim(*extra: Arg, ckpt: Maker = good_ckpt) -> Builder:
    """``python -m hybridmimic_rl.eval.sim2sim --checkpoint ... --runs 1 --steps 2 EXTRA``"""
    return lambda tmp, ctx: [*SIM2SIM, "--checkpoint", ckpt(tmp, ctx), "--runs", "1", "--steps", "2",
                             *_args(tmp, ctx, extra)]  # fmt: skip


def table(*extra: Arg, ckpts: tuple[Maker, ...] = (good_ckpt,)) -> Builder:
    """``python -m hybridmimic_rl.eval.sim2sim --table CKPT ... --runs 1 --steps 2 EXTRA``"""
    return lambda tmp, ctx: [*SIM2SIM, "--table", *(c(tmp, ctx) for c in ckpts), "--runs", "1", "--steps",
                             "2", *_args(tmp, ctx, extra)]  # fmt: skip


def track(*extra: Arg, ckpt: Maker = good_ckpt) -> Builder:
    """``python -m hybridmimic_rl.eval.track --checkpoint ... --episodes 2 EXTRA``"""
    return lambda tmp, ctx: [*TRACK, "--checkpoint", ckpt(tmp, ctx), "--episodes", "2",
                             *_args(tmp, ctx, extra)]  # fmt: skip


def run_folder(name: str = "run", rows: int = 6, header: tuple[str, ...] | None = None, cell: str = "",
               run_json: str = '{"run": "r", "task": "T1-Walk-Hybrid"}') -> Maker:  # fmt: skip
    """A joined-run folder ``in/<name>`` (run.json, metrics.csv of ``rows`` iterations); ``cell``
    replaces the last row's last value (e.g. text where a number belongs)."""

    def make(tmp: Path, ctx: Ctx) -> str:
        d = tmp / "in" / name
        d.mkdir(parents=True, exist_ok=True)
        (d / "run.json").write_text(run_json)
        cols = header or ("iteration", "chunk", "env_steps", "wall_s", "falls_per_1k_steps")
        lines = [",".join(cols)] + [",".join(f"{i + k:.1f}" for k in range(len(cols))) for i in range(rows)]
        if cell:
            lines[-1] = lines[-1].rsplit(",", 1)[0] + "," + cell
        (d / "metrics.csv").write_text("\n".join(lines) + "\n")
        return str(d)

    return make


def plot(*extra: Arg) -> Builder:
    return lambda tmp, ctx: [*PLOT, *_args(tmp, ctx, extra)]


def with_env(build: Builder, **env: str) -> Builder:
    return lambda tmp, ctx: (build(tmp, ctx), env)


RTC_54 = relabelled_ckpt("hybrid_fcs_rtc", "T1-Walk-Hybrid-FCS-RTC", cut=False)  # 54 outputs, 29 actions
BEYONDMIMIC = relabelled_ckpt("beyondmimic", "T1-Walk-BeyondMimic", cut=True)
OTHER_CLIP = edited_clip("joint_pos", lambda a: a + 0.1)
NOT_VARIANT = "'hybrid_fcs_rtc' has 29 entries, the checkpoint's actor outputs 54"
ABOVE_PHYSICS = "above the physics rate of"
