"""Bad input to the motion command lines, through the real CLI (subprocess), one row per case.

Every row must give: exit code 2, exactly one line on stderr naming the problem, no traceback,
and nothing written (the working folder's file list is unchanged). The table is meant to merge
into a project-wide bad-input table (issue 20).
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from hybridmimic_rl.motion.library import REPO_ROOT
from robots.t1.constants import DEFAULT_QPOS

CMU = Path("/work/shared/mocap/cmu")
RUN = CMU / "09_01.bvh"  # the smallest CMU clip (149 frames)
RETARGET = "hybridmimic_rl.motion.retarget"
IMPORTER = "hybridmimic_rl.motion.importers"


def _bvh_variant(tmp: Path, name: str, edit: Callable[[list[str]], list[str]]) -> Path:
    """A copy of 09_01.bvh with ``edit`` applied to its lines."""
    lines = RUN.read_text().splitlines()
    out = tmp / "in" / name
    out.parent.mkdir(exist_ok=True)
    out.write_text("\n".join(edit(lines)) + "\n")
    return out


def _motion_start(lines: list[str]) -> int:
    return next(i for i, line in enumerate(lines) if line.startswith("Frame Time:")) + 1


def _shift_channel(lines: list[str], channel: int, delta: float) -> list[str]:
    """Add ``delta`` to one root channel of every action frame (frame 0, the T-pose, kept)."""
    k = _motion_start(lines)
    out = lines[: k + 1]
    for line in lines[k + 1 :]:
        v = line.split()
        v[channel] = f"{float(v[channel]) + delta:.4f}"
        out.append(" ".join(v))
    return out


def _frame_time(value: str) -> Callable[[list[str]], list[str]]:
    return lambda lines: [f"Frame Time: {value}" if ln.startswith("Frame Time:") else ln for ln in lines]


def no_toe(tmp: Path) -> list[str]:
    p = _bvh_variant(tmp, "no_toe.bvh", lambda ls: [ln.replace("LeftToeBase", "LeftToe") for ln in ls])
    return [str(p), str(tmp / "out.npz")]


def off_ground(tmp: Path) -> list[str]:
    p = _bvh_variant(tmp, "air.bvh", lambda ls: _shift_channel(ls, 1, 200.0))  # Yposition +11 m
    return [str(p), str(tmp / "out.npz")]


def upside_down(tmp: Path) -> list[str]:
    p = _bvh_variant(tmp, "flip.bvh", lambda ls: _shift_channel(ls, 3, 180.0))  # root Zrotation: Y up -> down
    return [str(p), str(tmp / "out.npz")]


def frame_time(value: str) -> Callable[[Path], list[str]]:
    def build(tmp: Path) -> list[str]:
        return [str(_bvh_variant(tmp, "ft.bvh", _frame_time(value))), str(tmp / "out.npz")]

    return build


def retarget_args(*extra: str) -> Callable[[Path], list[str]]:
    return lambda tmp: [str(RUN), str(tmp / "out.npz"), *extra]


def not_bvh(tmp: Path) -> list[str]:
    p = tmp / "in" / "notes.bvh"
    p.parent.mkdir(exist_ok=True)
    p.write_text("this is not a motion file\n")
    return [str(p), str(tmp / "out.npz")]


def empty_folder(tmp: Path) -> list[str]:
    (tmp / "in").mkdir(exist_ok=True)
    return [str(tmp / "in"), str(tmp / "out")]


def _csv(tmp: Path) -> Path:
    q = np.tile(DEFAULT_QPOS, (5, 1))
    rows = np.concatenate([q[:, :3], q[:, 4:7], q[:, 3:4], q[:, 7:]], axis=1)  # quaternion xyzw
    p = tmp / "in" / "m.csv"
    p.parent.mkdir(exist_ok=True)
    np.savetxt(p, rows, delimiter=",", fmt="%.6f")
    return p


def importer_args(*extra: str) -> Callable[[Path], list[str]]:
    return lambda tmp: [str(_csv(tmp)), str(tmp / "out.npz"), *extra]


def truncated_npz(tmp: Path) -> list[str]:
    p = tmp / "in" / "cut.npz"
    p.parent.mkdir(exist_ok=True)
    np.savez(p, fps=np.array(50.0), joint_pos=np.zeros((10, 23)))
    p.write_bytes(p.read_bytes()[:100])
    return [str(p), str(tmp / "out.npz")]


def missing(name: str) -> Callable[[Path], list[str]]:
    return lambda tmp: [str(tmp / name), str(tmp / "out.npz")]


RATE = "must be a frame rate between 1 and 1000 Hz"
# (case id, module, arguments built in the test's folder, text the stderr line must contain)
CASES: list[tuple[str, str, Callable[[Path], list[str]], str]] = [
    ("retarget-fps-zero", RETARGET, retarget_args("--fps", "0"), f"argument --fps: {RATE}"),
    ("retarget-fps-negative", RETARGET, retarget_args("--fps", "-50"), f"argument --fps: {RATE}"),
    ("retarget-fps-nan", RETARGET, retarget_args("--fps", "nan"), f"argument --fps: {RATE}"),
    ("retarget-fps-absurd-high", RETARGET, retarget_args("--fps", "1e9"), "between 1 and 1000 Hz, got 1e9"),
    ("retarget-fps-absurd-low", RETARGET, retarget_args("--fps", "1e-9"), "between 1 and 1000 Hz, got 1e-9"),
    ("retarget-fps-text", RETARGET, retarget_args("--fps", "fast"), "argument --fps: must be a number"),
    ("retarget-time-scale", RETARGET, retarget_args("--time-scale", "slow"), "argument --time-scale"),
    ("retarget-trim-outside", RETARGET, retarget_args("--start", "5"), "trim window start=5 s"),
    ("retarget-trim-nan", RETARGET, retarget_args("--end", "nan"), "trim window"),
    ("retarget-unknown-option", RETARGET, retarget_args("--fsp", "50"), "unrecognized arguments: --fsp"),
    ("retarget-missing-file", RETARGET, missing("none.bvh"), "BVH file not found"),
    ("retarget-not-bvh", RETARGET, not_bvh, "notes.bvh:1: expected 'HIERARCHY'"),
    ("retarget-missing-joint", RETARGET, no_toe, "skeleton lacks joint(s) 'LeftToeBase'"),
    ("retarget-off-ground", RETARGET, off_ground, "actor off the ground"),
    ("retarget-upside-down", RETARGET, upside_down, "actor upside down"),
    ("retarget-frame-time-tiny", RETARGET, frame_time("1e-9"), "Frame Time 1e-09 s is 1e+09 fps"),
    ("retarget-frame-time-huge", RETARGET, frame_time("1000"), "Frame Time 1000 s is 0.001 fps"),
    ("retarget-frame-time-zero", RETARGET, frame_time("0"), "Frame Time must be > 0"),
    ("retarget-empty-folder", RETARGET, empty_folder, "no .bvh files in this folder"),
    ("import-fps-out-absurd", IMPORTER, importer_args("--fps-out", "1e9"), f"argument --fps-out: {RATE}"),
    ("import-fps-absurd-low", IMPORTER, importer_args("--fps", "1e-9"), f"argument --fps: {RATE}"),
    ("import-fps-zero", IMPORTER, importer_args("--fps", "0"), f"argument --fps: {RATE}"),
    ("import-fps-nan", IMPORTER, importer_args("--fps", "nan"), f"argument --fps: {RATE}"),
    ("import-fps-out-negative", IMPORTER, importer_args("--fps-out", "-50"), "argument --fps-out"),
    ("import-contact-height-nan", IMPORTER, importer_args("--contact-height", "nan"),
     "argument --contact-height"),
    ("import-missing-file", IMPORTER, missing("none.csv"), "motion file not found"),
    ("import-truncated-npz", IMPORTER, truncated_npz, "not a readable npz file"),
]


def _listing(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


@pytest.mark.parametrize(("module", "build", "expected"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_one_line_exit_2_nothing_written(tmp_path, module, build, expected):
    args = build(tmp_path)
    before = _listing(tmp_path)
    env = {**os.environ, "PYTHONPATH": str(REPO_ROOT)}
    r = subprocess.run([sys.executable, "-m", module, *args], cwd=tmp_path, env=env, capture_output=True,
                       text=True, timeout=120)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert expected in lines[0], lines[0]
    assert _listing(tmp_path) == before  # nothing written, no temporary file left
