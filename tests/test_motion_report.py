"""The library's gate report (``python -m hybridmimic_rl.motion.quality FOLDER``): one row per clip
with duration, skate, hover, flight acceleration, joint-limit margin, ZMP margin, peak joint speed
and the gates (mocap clips are judged for ZMP and joint speed too); exit 1 when a clip fails a
gate, 2 for a folder without clips."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hybridmimic_rl.motion import quality as Q
from hybridmimic_rl.motion.clip import clip_from_trajectory
from hybridmimic_rl.motion.compact import load_compact, save_compact
from hybridmimic_rl.motion.library import MOCAP_DIR, MOTION_DIR
from hybridmimic_rl.motion.quality.__main__ import main
from hybridmimic_rl.motion.quality.report import clip_row
from hybridmimic_rl.motion.retarget import retarget_bvh
from robots.t1.constants import DEFAULT_QPOS, JOINT_NAMES, VELOCITY_LIMIT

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
    # the shipped jump_cmu (joint-speed bound, stance balance with a flat-footed push-off) passes every
    # gate, zmp by +11.6 mm, vertical_force (docs/MOTIONS.md, "Gates of the mocap clips"); its joint
    # speed peaks at the bound
    assert re.fullmatch(r"all \d+ pass \|", r["jump_cmu"][-1]) and MOCAP_FAILS["jump_cmu"] == set()
    assert r["jump_cmu"][7] == "12" and r["jump_cmu"][8] == "-0.000"  # ZMP margin mm, min vertical force
    speed = Q.gate_joint_speed(Q.clip_qpos(load_compact(tmp_path / "mocap" / "jump_cmu.npz")), 50.0)
    assert speed.passed and speed.value == pytest.approx(0.98, abs=1e-3)  # 0.98 x limit: SPEED_SHARE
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


# Every retargeted CMU clip passes every gate of the library report, with the stance balance step
# (scripts/make_mocap.py: BALANCE), the pushing CoM height (PUSH; not kick_cmu) and, for kick_cmu,
# walk_to_squat_cmu (139_06 cut at 10.6 s, before the trial's fast stand-up) and run_circle_cmu (77_12
# from 5.62 s, Froude timing slowed 2.1x), the last edit that makes the floor push (FLOOR_PUSH,
# retarget_vertical.py); docs/MOTIONS.md, "Gates of the mocap clips".
# Pinned here so that any change, a new failure, shows; the built-in clips pass every gate.
MOCAP_FAILS = {
    "backstep_cmu": set(),
    "jump_cmu": set(),
    "kick_cmu": set(),
    "run_circle_cmu": set(),
    "sidestep_cmu": set(),
    "walk_cmu": set(),
    "walk_to_squat_cmu": set(),
}


def test_report_of_the_library_every_clip_passes(capsys):
    assert main([str(MOTION_DIR)]) == 0  # every clip passes every gate: exit code 0
    r = rows(capsys.readouterr().out)
    assert r["arm_wave"][3] == "0.0 / 0.0" and r["arm_wave"][4] == "0.0"  # feet never move, never lift
    built_ins = {name for name, row in r.items() if row[1] == "built-in"}
    assert {"walk", "walk_to_kneel", "run_circle", "jump"} <= built_ins
    for name in built_ins:
        assert re.fullmatch(r"all \d+ pass \|", r[name][-1]), (name, r[name][-1])
    mocap = {name: row[-1].removesuffix(" |") for name, row in r.items() if row[1] == "mocap"}
    assert set(mocap) == set(MOCAP_FAILS)
    for name, gates in mocap.items():
        if not MOCAP_FAILS[name]:
            assert re.fullmatch(r"all \d+ pass", gates), (name, gates)
            continue
        assert gates.startswith("FAIL "), (name, gates)
        failed = {part.split()[0] for part in gates[len("FAIL "):].split("; ")}
        assert failed == MOCAP_FAILS[name], (name, gates)


def standing(T: int = 50) -> np.ndarray:
    q = np.tile(DEFAULT_QPOS, (T, 1))
    q[:, 2] += 0.00085  # home pose has the soles 0.85 mm below the floor
    return q


def mocap_clip(q: np.ndarray, fps: float = 50.0):
    """A clip of ``qpos`` that the report takes for a retargeted one (``meta["generator"]``)."""
    return clip_from_trajectory(q[:, :3], q[:, 3:7], q[:, 7:], fps, JOINT_NAMES, {"generator": "retarget"})


def test_a_mocap_clip_is_judged_for_zmp_and_joint_speed():
    row = clip_row("still", mocap_clip(standing()))
    assert row.kind == "mocap" and not row.failed
    assert {"zmp", "joint_speed"} <= {g.name for g in row.gates}
    assert row.gate("zmp").value > 0.05 and row.gate("joint_speed").value == 0.0
    retarget_gates = {g.name for g in Q.clip_gates(mocap_clip(standing()))}
    assert not {"zmp", "joint_speed"} & retarget_gates


def test_a_mocap_clip_faster_than_a_motor_fails_joint_speed():
    q = standing()
    j = JOINT_NAMES.index("AAHead_yaw")
    q[20:, 7 + j] = np.minimum(np.arange(30) * 0.4, 1.2)  # 0.4 rad per frame: 20 rad/s, limit 18
    row = clip_row("fast_head", mocap_clip(q))
    assert [g.name for g in row.failed] == ["joint_speed"]  # the feet and the CoM stay put
    g = row.gate("joint_speed")
    assert g.value == pytest.approx(20.0 / VELOCITY_LIMIT[j]) and "AAHead_yaw" in g.detail
    assert all(g.passed for g in Q.clip_gates(mocap_clip(q)))  # the retarget gates do not see it


def test_a_mocap_clip_with_the_com_outside_the_feet_fails_zmp():
    """Standing still on the left foot, the right one lifted, the CoM between the feet: the ZMP
    (the CoM, nothing accelerates) is outside the left foot, which every kinematic gate allows."""
    q = standing()
    q[:, 7 + JOINT_NAMES.index("Right_Hip_Pitch")] = -0.6
    q[:, 7 + JOINT_NAMES.index("Right_Knee_Pitch")] = 1.2
    clip = mocap_clip(q)
    assert (clip.contact == [1.0, 0.0]).all()
    row = clip_row("one_foot", clip)
    assert [g.name for g in row.failed] == ["zmp"]
    assert -0.08 < row.gate("zmp").value < -0.03  # the CoM is 3-8 cm inside of the left foot's edge
    assert all(g.passed for g in Q.clip_gates(clip))


def test_report_table_has_the_zmp_margin_and_the_joint_speed(tmp_path, capsys):
    q = standing()
    q[20:, 7 + JOINT_NAMES.index("AAHead_yaw")] = np.minimum(np.arange(30) * 0.4, 1.2)
    save_compact(mocap_clip(q), tmp_path / "fast_head.npz")
    assert main([str(tmp_path)]) == 1
    r = rows(capsys.readouterr().out)["fast_head"]
    assert r[1] == "mocap" and int(r[7]) > 50 and r[9] == "1.111 (AAHead_yaw)"
    assert r[-1] == "FAIL joint_speed 1.11 > 1 |"
