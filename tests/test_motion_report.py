"""The library's gate report (``python -m hybridmimic_rl.motion.quality FOLDER``): one row per clip
with duration, skate, hover, flight acceleration, joint-limit margin and the gates; exit 1 when a
clip fails a gate, 2 for a folder without clips."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

from hybridmimic_rl.motion.compact import save_compact
from hybridmimic_rl.motion.library import MOCAP_DIR, MOTION_DIR
from hybridmimic_rl.motion.quality.__main__ import main
from hybridmimic_rl.motion.retarget import retarget_bvh

ROOT = Path(__file__).resolve().parents[1]


def rows(out: str) -> dict[str, list[str]]:
    return {line.split(" | ")[0].strip("| `"): [c.strip() for c in line.split(" | ")]
            for line in out.splitlines() if line.startswith("| `")}


def test_report_of_a_folder_names_the_failing_clip(tmp_path, capsys):
    shutil.copy(MOTION_DIR / "arm_wave.npz", tmp_path)
    (tmp_path / "mocap").mkdir()
    shutil.copy(MOCAP_DIR / "jump_cmu.npz", tmp_path / "mocap")
    kick, _ = retarget_bvh(ROOT / "data" / "mocap" / "cmu" / "10_06_excerpt.bvh")  # fails glitch + skate
    save_compact(kick, tmp_path / "mocap" / "kick_tail.npz")
    out_md = tmp_path / "report.md"
    assert main([str(tmp_path), "--out", str(out_md)]) == 1
    out = capsys.readouterr().out
    r = rows(out)
    assert list(r) == ["arm_wave", "jump_cmu", "kick_tail"]  # the folder's clips first, then sub-folders
    assert r["arm_wave"][1] == "built-in" and r["arm_wave"][2] == "6.02" and r["arm_wave"][5] == "-"
    assert r["arm_wave"][-1].startswith("all ") and r["arm_wave"][-1].endswith(" pass |")
    assert r["jump_cmu"][1] == "mocap" and r["jump_cmu"][5].startswith("-9.81 (")  # ballistic flight
    assert "FAIL glitch" in r["kick_tail"][-1] and "foot_skate" in r["kick_tail"][-1]
    assert "2 of 3 clips pass every gate; failing: kick_tail" in out
    assert out_md.read_text().splitlines()[0].startswith("| clip | kind | s | skate")


def test_report_refuses_a_folder_without_clips(tmp_path):
    res = subprocess.run([sys.executable, "-m", "hybridmimic_rl.motion.quality", str(tmp_path)],
                         capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 2 and res.stdout == ""
    prog = "python -m hybridmimic_rl.motion.quality"
    want = f"{prog}: error: {tmp_path}: no .npz clips in this folder or below it"
    assert res.stderr.strip().splitlines() == [want]


def test_report_of_the_library_passes_and_a_standing_clip_is_still(capsys):
    assert main([str(MOTION_DIR)]) == 0  # the shipped library: every clip passes every gate
    r = rows(capsys.readouterr().out)
    assert r["arm_wave"][3] == "0.0 / 0.0" and r["arm_wave"][4] == "0.0"  # feet never move, never lift
    assert {"walk_to_squat_cmu", "backstep_cmu", "run_circle_cmu", "walk_to_kneel"} <= set(r)
