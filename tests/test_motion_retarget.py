"""BVH parsing / FK and CMU -> T1 retargeting on the CMU excerpts kept in data/mocap/cmu/ (nothing
outside the checkout): gates, Froude timing and ballistic flights, trim windows, the single-file
and batch command lines, and "a failed gate means no clip"."""

from __future__ import annotations

import re
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from hybridmimic_rl.motion import quality as Q
from hybridmimic_rl.motion.bvh import BVHError, forward_kinematics, parse_bvh
from hybridmimic_rl.motion.retarget import BVH_TO_M, human_keypoints, leg_scale, retarget_bvh, t1_dims
from hybridmimic_rl.motion.retarget_checks import RetargetInputError
from hybridmimic_rl.motion.retarget_cli import main
from hybridmimic_rl.motion.retarget_keypoints import raw_keypoints
from robots.t1.constants import GRAVITY

CMU = Path(__file__).resolve().parents[1] / "data" / "mocap" / "cmu"
BACK, JUMP, KICK = CMU / "76_11_excerpt.bvh", CMU / "16_07_excerpt.bvh", CMU / "10_06_excerpt.bvh"
# excerpt -> (frame lines incl. the T-pose, Frame Time), from data/mocap/cmu/README.md
EXCERPTS = {"76_11": (148, 0.0166666), "38_03": (83, 0.0166666), "16_07": (140, 0.0166666),
            "10_06": (78, 0.0166666), "139_06": (82, 0.0083333)}

TINY = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT Child
  {
    OFFSET 0 1 0
    CHANNELS 3 Zrotation Yrotation Xrotation
    End Site
    {
      OFFSET 0 0 2
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.01
1 2 3 0 0 0 0 0 0
1 2 3 90 0 0 0 90 0
"""


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "x.bvh"
    p.write_text(text)
    return p


def test_tiny_bvh_fk_matches_hand_computation(tmp_path):
    m = parse_bvh(_write(tmp_path, TINY))
    assert m.fps == pytest.approx(100.0) and m.frames.shape == (2, 9)
    pos, _, ends = forward_kinematics(m)
    np.testing.assert_allclose(pos[0, 1], [1, 3, 3])
    np.testing.assert_allclose(ends[0, 1], [1, 3, 5])
    # frame 1: root Rz(90): child offset (0,1,0) -> (-1,0,0); child Ry(90): end (0,0,2) -> (2,0,0),
    # then the root's Rz(90) -> (0,2,0)
    np.testing.assert_allclose(pos[1, 1], [0, 2, 3], atol=1e-12)
    np.testing.assert_allclose(ends[1, 1], [0, 4, 3], atol=1e-12)


@pytest.mark.parametrize(
    "old,new,match",
    [
        ("CHANNELS 3 Zrotation Yrotation Xrotation", "CHANNELS 2 Zrotation Yrotation",
         r"x\.bvh:9: .*2 channels"),
        ("  JOINT Child", "  JOYNT Child", r"x\.bvh:6: unexpected token 'JOYNT'"),
        ("1 2 3 90 0 0 0 90 0\n", "", r"x\.bvh:\d+: truncated motion: 1 frame lines, 'Frames:' says 2"),
        ("1 2 3 90 0 0 0 90 0", "1 2 3 90 0 0 0 90", r"x\.bvh:20: frame 1 has 8 values, expected 9"),
        ("Frame Time: 0.01", "Frame Time: abc", r"x\.bvh:18: expected numbers"),
    ],
)
def test_malformed_bvh_errors_name_file_and_line(tmp_path, old, new, match):
    assert old in TINY
    with pytest.raises(BVHError, match=match):
        parse_bvh(_write(tmp_path, TINY.replace(old, new)))


@pytest.mark.parametrize("name", list(EXCERPTS))
def test_excerpts_parse_with_readme_facts(name):
    m = parse_bvh(CMU / f"{name}_excerpt.bvh")
    frames, frame_time = EXCERPTS[name]
    assert m.frames.shape == (frames, 96) and len(m.joints) == 31
    assert m.frame_time == pytest.approx(frame_time)
    pos, _, _ = forward_kinematics(m)
    assert 0.85 < pos[0, 0, 1] * BVH_TO_M < 1.05  # T-pose hips height: an adult, in metres


@pytest.fixture(scope="module")
def retargeted():
    return {"back": retarget_bvh(BACK), "jump": retarget_bvh(JUMP)}


def test_backward_steps_pass_every_gate_and_keep_a_foot_down(retargeted):
    clip, stance = retargeted["back"]
    res = Q.clip_gates(clip)
    assert all(g.passed for g in res), "\n".join(str(g) for g in res)
    assert {g.name for g in res} >= {"foot_skate", "foot_hover", "contact_schedule", "glitch"}
    assert stance.any(axis=1).all() and clip.contact.max(axis=1).min() == 1.0  # no frame without a foot down
    assert clip.meta["time_factor"] == 1.0 and clip.meta["flights"] == []
    root = clip.body_pos_w[:, 0]
    assert root[0, :2] == pytest.approx([-0.05, 0.0], abs=0.08)  # starts at the origin facing +x
    assert root[0, 0] - root[-1, 0] > 0.9  # three large steps backwards (-x)
    assert 0.55 < clip.meta["scale"] < 0.8
    assert clip.meta["bvh_frames"] == [1, 147] and clip.meta["bvh_frames_total"] == 147


def test_jump_flight_is_ballistic_on_every_frame(retargeted):
    """The 16_07 jump: one flight, confirmed by the human CoM falling at -g; Froude timing; the
    robot CoM falls at -g on every judged flight frame (the ballistic edit)."""
    clip, _ = retargeted["jump"]
    (flight,) = clip.meta["flights"]
    assert abs(flight["com_acc"] + GRAVITY) < 0.2 * GRAVITY and flight["why"] == "ballistic"
    assert clip.meta["time_factor"] == pytest.approx(np.sqrt(clip.meta["scale"]))
    _, fl = Q.schedule_masks(clip.meta, clip.num_frames, clip.fps)
    (f,) = Q.flights(Q.kinematics(Q.clip_qpos(clip)).com[:, 2], fl, clip.fps)
    assert f.acc.size >= 15
    np.testing.assert_allclose(f.acc, -GRAVITY, rtol=0.01)
    res = {g.name: g for g in Q.clip_gates(clip)}
    assert all(g.passed for g in res.values()) and res["flight_spread"].value < 0.01


def test_trim_window_and_frames_used():
    clip, _ = retarget_bvh(JUMP, start=0.5, end=1.5, time_scale="none")
    assert clip.meta["bvh_frames"] == [1 + 30, 1 + 90]  # 0.5 s and 1.5 s at 60 fps
    assert clip.meta["trim_s"] == [0.5, 1.5] and clip.num_frames == 51  # 1.0 s at 50 fps
    assert np.linalg.norm(clip.body_pos_w[0, 0, :2]) < 0.12  # starts at the origin (crouched: trunk ahead)


def ballistic_motion(flight: float = 0.4, stand: float = 0.8):
    """76_11's skeleton in its zero pose (a T-pose), standing, then a ballistic hop of ``flight``
    seconds (root height ``y0 + v t - g t^2 / 2`` in file units), then standing again (120 fps)."""
    m = parse_bvh(BACK)
    zero = replace(m, frames=np.zeros((2, m.frames.shape[1])))
    pos, _, ends = forward_kinematics(zero)
    y0 = -np.nanmin(np.r_[pos[0, :, 1], ends[0, :, 1]])  # hips height with the soles on y = 0
    t = np.arange(int(round((2 * stand + flight) * 120)) + 1) / 120.0
    tau = np.clip(t - stand, 0.0, flight)
    y = y0 + (GRAVITY * flight / 2 * tau - GRAVITY * tau**2 / 2) / BVH_TO_M
    frames = np.zeros((len(t) + 1, m.frames.shape[1]))
    frames[1:, 1] = y  # frame 0 stays the T-pose
    frames[0, 1] = y0
    return replace(m, frames=frames, frame_time=1 / 120.0, path="ballistic.bvh")


def test_froude_keeps_a_ballistic_hop_at_minus_g():
    """Hand-made ballistic hop: hips scaled by s fall at -g on the Froude clock, at -s g on the
    human one; the retargeter confirms the flight (human CoM at -g), picks Froude timing and the
    robot's CoM falls at -g on every flight frame."""
    motion = ballistic_motion()
    raw = raw_keypoints(motion)
    end = (motion.frames.shape[0] - 2) / 120.0
    kp, _ = human_keypoints(motion.path, raw, 120.0, 50.0, 0.0, end)
    s = leg_scale(kp, t1_dims())
    for factor, want in ((np.sqrt(s), -GRAVITY), (1.0, -GRAVITY * s)):
        kp, _ = human_keypoints(motion.path, raw, 120.0, 50.0, 0.0, end, factor)
        z = s * kp["hips"][:, 2]
        (a, b), = Q.stance_intervals(z > z[0] + 1e-6)
        assert Q.flight_acceleration(z, 50.0, a, b) == pytest.approx(want, rel=0.01)
    clip, _ = retarget_bvh(motion, time_scale="auto")
    assert clip.meta["time_factor"] == pytest.approx(np.sqrt(s)) and len(clip.meta["flights"]) == 1
    res = {g.name: g for g in Q.clip_gates(clip)}
    assert res["flight_gravity"].passed and res["flight_spread"].passed and res["flight_spread"].value < 0.05


def test_slowed_froude_hop_lasts_longer_and_stays_ballistic():
    """``slow`` on top of Froude timing (run_circle_cmu's 2.1x): the robot clock is ``sqrt(s) slow``,
    the clip and its flight ``slow`` times longer than the Froude clip's (within a frame), and the
    flight edit keeps the CoM at -g on every flight frame of the longer flight. A factor below 1,
    NaN or a word is refused before the IK."""
    motion = ballistic_motion(flight=0.3)
    froude, _ = retarget_bvh(motion, time_scale="auto")
    slow, _ = retarget_bvh(motion, time_scale="auto", slow=1.5)
    s = slow.meta["scale"]
    assert slow.meta["time_factor"] == pytest.approx(1.5 * np.sqrt(s)) and slow.meta["slow"] == 1.5
    assert abs(slow.num_frames - 1 + 1.5 * (1 - froude.num_frames)) <= 1
    flights = [Q.schedule_masks(c.meta, c.num_frames, c.fps)[1].sum() for c in (froude, slow)]
    assert abs(flights[1] - 1.5 * flights[0]) <= 2
    res = {g.name: g for g in Q.clip_gates(slow)}
    assert res["flight_gravity"].passed and res["flight_spread"].passed and res["flight_spread"].value < 0.05
    for bad in (0.5, float("nan"), "x"):
        with pytest.raises(RetargetInputError):
            retarget_bvh(motion, slow=bad)


def test_cli_writes_a_loadable_clip(tmp_path, capsys):
    """76_11 with the stance balance step passes every gate of the library report (zmp and
    joint_speed included): written, exit 0, and it loads with the frame count of the trim."""
    from hybridmimic_rl.motion.clip import load_clip

    out = tmp_path / "back.npz"
    assert main([str(BACK), str(out), "--fps", "30", "--balance"]) == 0
    clip = load_clip(out)
    # 146 frame intervals of the Frame Time .0166666 s = 2.43333 s: 72 intervals at 30 fps, 73 frames
    assert int(np.floor(146 * 0.0166666 * 30.0 + 1e-9)) + 1 == 73
    assert clip.fps == 30.0 and clip.joint_pos.shape[0] == 73 and clip.meta["balance"]
    printed = capsys.readouterr().out
    assert "quality gates:" in printed and "FAIL" not in printed
    for gate in ("foot_skate", "zmp", "joint_speed"):  # the gate table: "  name   PASS   value ..."
        assert re.search(rf"^ +{gate} +PASS ", printed, re.M), gate
    assert all(g.passed for g in Q.clip_gates(clip, dynamic=True))  # the file, judged again


def test_cli_a_clip_failing_only_zmp_is_not_written(tmp_path, capsys):
    """Without the balance step 76_11's kinematic retarget passes every kinematic gate but its CoM
    stays between the feet in single support: the ZMP gate (a gate of the library report) fails, so
    no clip is written, exit 1, stderr names zmp with its value and limit. --keep-failed writes it."""
    out = tmp_path / "back.npz"
    assert main([str(BACK), str(out), "--fps", "30"]) == 1
    assert not out.exists() and list(tmp_path.iterdir()) == []
    cap = capsys.readouterr()
    err = cap.err.strip().splitlines()
    assert len(err) == 1, err  # zmp alone, below its limit, with its detail; nothing else failed
    assert re.fullmatch(r".*: gates failed: zmp -0\.\d+ < 0\.005 \(m min distance inside support .*\) "
                        r"\(not written; --keep-failed writes it\)", err[0]), err
    assert " > " not in err[0], err  # no other gate (they fail above their limits)
    for gate, flag in (("foot_skate", "PASS"), ("glitch", "PASS"), ("zmp", "FAIL"), ("joint_speed", "PASS")):
        assert re.search(rf"^ +{gate} +{flag} ", cap.out, re.M), (gate, cap.out)
    assert main([str(BACK), str(out), "--fps", "30", "--keep-failed"]) == 1 and out.is_file()
    assert "(gates failed, --keep-failed)" in capsys.readouterr().out


def test_cli_failed_gate_means_no_clip(tmp_path, capsys):
    """10_06 after the kick: crossed-leg steps the T1's hip-roll range cannot make, so the IK jumps
    (glitch) and a stance foot skates. No clip is written and the exit code is 1; stderr names each
    failed gate with its value and limit. --keep-failed writes it, and still exits 1."""
    out = tmp_path / "kick.npz"
    assert main([str(KICK), str(out)]) == 1
    assert not out.exists() and list(tmp_path.iterdir()) == []
    err = capsys.readouterr().err
    assert "gates failed: glitch" in err and "> 1 (root position jumps" in err and "not written" in err
    assert main([str(KICK), str(out), "--keep-failed"]) == 1 and out.is_file()
    assert "(gates failed, --keep-failed)" in capsys.readouterr().out


def test_batch_folder_with_a_bad_file_and_a_failing_clip(tmp_path, capsys):
    from hybridmimic_rl.motion.compact import load_compact

    src, dst = tmp_path / "in", tmp_path / "out"
    src.mkdir()
    shutil.copy(BACK, src / "back.bvh")
    shutil.copy(KICK, src / "kick.bvh")
    (src / "broken.bvh").write_text(BACK.read_text().replace("RightFoot", "RFoot"))
    (src / "readme.txt").write_text("not a clip")
    # --balance: 76_11 passes every gate of the library report with it (zmp too); 10_06 fails anyway
    assert main([str(src), str(dst), "--compact", "--balance"]) == 1
    cap = capsys.readouterr()
    assert sorted(p.name for p in dst.iterdir()) == ["back.npz"]  # no broken/kick clip, no temp file
    rows = {line.split(" | ")[0].strip("| "): line for line in cap.out.splitlines() if line.startswith("| ")}
    assert set(rows) == {"clip", "back", "broken", "kick"}
    assert "FAILED (not written):" in rows["broken"]
    assert "skeleton lacks joint(s) 'RightFoot'" in rows["broken"]
    assert "FAILED (not written): gates failed:" in rows["kick"] and "glitch " in rows["kick"]
    skate = re.search(r"foot_skate (\d+\.\d+) > 0\.03 \(m/s", rows["kick"])
    assert skate and float(skate.group(1)) > 0.1, rows["kick"]  # the crossed-leg steps skate
    def cells(name: str) -> dict[str, str]:
        return dict(zip(*([c.strip() for c in rows[r].strip().strip("|").split("|")] for r in ("clip", name)),
                        strict=True))

    for gate in ("glitch", "foot_skate", "zmp", "joint_speed"):
        assert cells("back")[gate].startswith("PASS "), (gate, rows["back"])
    for gate in ("glitch", "foot_skate"):
        assert cells("kick")[gate].startswith("FAIL "), (gate, rows["kick"])
    assert rows["back"].endswith("| written |") and "FAIL" not in rows["back"]
    assert "1 of 3 clips written" in cap.out and "failed: broken, kick" in cap.out
    assert "[" + "#" * 30 + "] 3/3" in cap.err  # the progress bar reached the end
    back = load_compact(dst / "back.npz")
    assert back.num_frames == 122 and back.meta["source"].endswith("back.bvh")
    # without the balance step 76_11 fails zmp: --keep-failed writes both clips, exit 1
    assert main([str(src), str(dst), "--compact", "--keep-failed"]) == 1
    assert sorted(p.name for p in dst.iterdir()) == ["back.npz", "kick.npz"]
