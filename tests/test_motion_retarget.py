"""BVH parsing / FK, CMU -> T1 retargeting (files read from /work/shared/mocap/cmu, not copied),
trim windows, Froude timing, the single-file and batch command lines."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hybridmimic_rl.motion import quality as Q
from hybridmimic_rl.motion.bvh import BVHError, forward_kinematics, parse_bvh
from hybridmimic_rl.motion.retarget import BVH_TO_M, human_keypoints, leg_scale, retarget_bvh, t1_dims
from hybridmimic_rl.motion.retarget_cli import main

CMU = Path("/work/shared/mocap/cmu")
# file -> (frames incl. T-pose, frame-0 Hips height in file units), from the folder's README
CLIPS = {"07_01": (317, 15.75), "09_01": (149, 17.64), "16_07": (423, 17.81), "83_66": (673, 18.09),
         "10_06": (573, 17.68)}
pytestmark = pytest.mark.skipif(not CMU.is_dir(), reason=f"{CMU} (CMU mocap clips) not present")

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


@pytest.mark.parametrize("name", list(CLIPS))
def test_cmu_files_parse_with_readme_facts(name):
    m = parse_bvh(CMU / f"{name}.bvh")
    frames, hips_y = CLIPS[name]
    assert m.frames.shape == (frames, 96) and len(m.joints) == 31
    assert m.fps == pytest.approx(120.0, rel=1e-4)
    pos, _, _ = forward_kinematics(m)
    assert pos[0, 0, 1] == pytest.approx(hips_y, abs=0.01)
    assert 0.85 < pos[0, 0, 1] * BVH_TO_M < 1.05


@pytest.fixture(scope="module")
def retargeted():
    return {name: retarget_bvh(CMU / f"{name}.bvh", fps=50.0) for name in CLIPS}


def _qpos(clip) -> np.ndarray:
    return np.concatenate([clip.body_pos_w[:, 0], clip.body_quat_w[:, 0], clip.joint_pos], axis=1)


@pytest.mark.parametrize("name", list(CLIPS))
def test_retargeted_clip_passes_gates(retargeted, name):
    clip, _ = retargeted[name]
    frames = CLIPS[name][0]
    factor = clip.meta["time_factor"]
    assert clip.fps == 50.0
    assert clip.joint_pos.shape[0] == int(np.floor((frames - 2) / 120.0 * factor * 50.0 + 1e-9)) + 1
    res = Q.run_gates(_qpos(clip), clip.fps, clip.contact, zmp=False, alternate=name == "07_01", flight=False)
    assert all(g.passed for g in res), "\n".join(str(g) for g in res)
    assert 0.55 < clip.meta["scale"] < 0.8
    assert clip.contact.max(axis=0).min() == 1.0  # both feet touch the floor at some point


def test_retargeted_walk_faces_and_moves_forward(retargeted):
    clip, human_contact = retargeted["07_01"]
    root = clip.body_pos_w[:, 0]
    assert root[0, :2] == pytest.approx([-0.0625, 0.0], abs=0.08)  # hips start at the origin
    assert root[-1, 0] - root[0, 0] > 1.5  # 2.6 s of walking forward (+x)
    assert abs(root[-1, 1] - root[0, 1]) < 0.4
    assert human_contact.mean() > 0.3
    assert 0.6 < root[:, 2].mean() < 0.7


def test_cli_writes_a_loadable_clip(tmp_path, capsys):
    from hybridmimic_rl.motion.clip import load_clip

    out = tmp_path / "run.npz"
    assert main([str(CMU / "09_01.bvh"), str(out), "--fps", "30", "--time-scale", "none"]) == 0
    clip = load_clip(out)
    assert clip.fps == 30.0 and clip.joint_pos.shape[0] == int(np.floor(147 / 120.0 * 30.0 + 1e-9)) + 1
    printed = capsys.readouterr().out
    assert "quality gates:" in printed and "joint_limits" in printed and "PASS" in printed


FLIGHT = [("07_01", False), ("83_66", False), ("09_01", True), ("16_07", True)]


@pytest.mark.parametrize(("name", "froude"), FLIGHT)
def test_auto_time_scale_uses_froude_only_with_flight(retargeted, name, froude):
    meta = retargeted[name][0].meta
    assert meta["time_scale"] == "auto"
    assert (meta["human_flight_s"] > 0) == froude
    assert meta["time_factor"] == pytest.approx(np.sqrt(meta["scale"]) if froude else 1.0)


def test_jump_flight_gravity_with_and_without_froude(retargeted):
    """The 16_07 jump's flight: -g with Froude timing (auto), ~ -s g with the human's clock."""
    froude = Q.clip_gates(retargeted["16_07"][0])
    none, _ = retarget_bvh(CMU / "16_07.bvh", start=1.2, time_scale="none")
    human = Q.clip_gates(none)
    g_f, g_h = (next(g for g in res if g.name == "flight_gravity") for res in (froude, human))
    assert g_f.passed and not g_h.passed
    assert 0.25 < g_h.value < 0.45  # |a + g| / g with a ~ -s g, s = 0.62


def test_trim_window_and_frames_used():
    clip, _ = retarget_bvh(CMU / "16_07.bvh", start=1.2, end=2.2, time_scale="none")
    assert clip.meta["bvh_frames"] == [1 + 144, 1 + 264]  # 1.2 s and 2.2 s at 120 fps
    assert clip.meta["trim_s"] == [1.2, 2.2]
    assert clip.num_frames == 51  # 1.0 s at 50 fps
    assert clip.body_pos_w[0, 0, :2] == pytest.approx([-0.0625, 0.0], abs=0.08)  # starts at the origin


def ballistic_motion(flight: float = 0.4, stand: float = 0.8):
    """07_01's skeleton in its zero pose (a T-pose), standing, then a ballistic hop of ``flight``
    seconds (root height ``y0 + v t - g t^2 / 2`` in file units), then standing again."""
    from dataclasses import replace

    m = parse_bvh(CMU / "07_01.bvh")
    zero = replace(m, frames=np.zeros((2, m.frames.shape[1])))
    pos, _, ends = forward_kinematics(zero)
    y0 = -np.nanmin(np.r_[pos[0, :, 1], ends[0, :, 1]])  # hips height with the soles on y = 0
    t = np.arange(int(round((2 * stand + flight) * 120)) + 1) / 120.0
    tau = np.clip(t - stand, 0.0, flight)
    y = y0 + (9.81 * flight / 2 * tau - 9.81 * tau**2 / 2) / BVH_TO_M
    frames = np.zeros((len(t) + 1, m.frames.shape[1]))
    frames[1:, 1] = y  # frame 0 stays the T-pose
    frames[0, 1] = y0
    return replace(m, frames=frames, path="ballistic.bvh")


def test_froude_keeps_a_ballistic_hop_at_minus_g():
    """Hand-made ballistic hop: hips scaled by s fall at -g on the Froude clock, at -s g on the
    human one; the retargeted clip's flight gate passes with Froude and fails without."""
    motion = ballistic_motion()
    kp, _ = human_keypoints(motion, 50.0)
    s = leg_scale(kp, t1_dims())
    for factor, want in ((np.sqrt(s), -9.81), (1.0, -9.81 * s)):
        kp, _ = human_keypoints(motion, 50.0, time_factor=factor)
        z = s * kp["hips"][:, 2]
        air = z > z[0] + 1e-6
        (a, b), = Q.flight_intervals(air)
        assert Q.flight_acceleration(z, 50.0, a, b) == pytest.approx(want, rel=0.01)
    froude, _ = retarget_bvh(motion, time_scale="auto")
    none, _ = retarget_bvh(motion, time_scale="none")
    assert froude.meta["time_factor"] == pytest.approx(np.sqrt(s))
    g_f = next(g for g in Q.clip_gates(froude) if g.name == "flight_gravity")
    g_n = next(g for g in Q.clip_gates(none) if g.name == "flight_gravity")
    assert g_f.passed and g_f.value < 0.1, g_f
    assert not g_n.passed and g_n.value > 0.25, g_n


def test_cli_strict_refuses_a_failing_clip(tmp_path, capsys):
    """10_06's leaping kick fails flight_gravity (docs/MOTIONS.md): --strict -> exit 1, nothing
    written; without --strict the clip is written and the table shows the FAIL."""
    out = tmp_path / "kick.npz"
    args = [str(CMU / "10_06.bvh"), str(out), "--start", "1.0", "--end", "4.6"]
    assert main([*args, "--strict"]) == 1
    assert not out.exists() and list(tmp_path.iterdir()) == []
    assert "gates failed: flight_gravity" in capsys.readouterr().err
    assert main(args) == 0 and out.is_file()
    assert "flight_gravity     FAIL" in capsys.readouterr().out


def test_batch_folder_with_one_bad_file(tmp_path, capsys):
    import shutil

    from hybridmimic_rl.motion.compact import load_compact

    src, dst = tmp_path / "in", tmp_path / "out"
    src.mkdir()
    shutil.copy(CMU / "09_01.bvh", src / "run.bvh")
    shutil.copy(CMU / "07_01.bvh", src / "walk.bvh")
    (src / "broken.bvh").write_text((CMU / "09_01.bvh").read_text().replace("RightFoot", "RFoot"))
    (src / "readme.txt").write_text("not a clip")
    assert main([str(src), str(dst), "--compact"]) == 1
    cap = capsys.readouterr()
    assert sorted(p.name for p in dst.iterdir()) == ["run.npz", "walk.npz"]  # no broken.npz, no temp file
    rows = {line.split(" | ")[0].strip("| "): line for line in cap.out.splitlines() if line.startswith("| ")}
    assert set(rows) == {"clip", "broken", "run", "walk"}
    assert "FAILED:" in rows["broken"] and "skeleton lacks joint(s) 'RightFoot'" in rows["broken"]
    assert rows["walk"].endswith("| written |") and "PASS" in rows["walk"]
    assert "2 of 3 clips written" in cap.out and "failed: broken" in cap.out
    assert "[" + "#" * 30 + "] 3/3" in cap.err  # the progress bar reached the end
    walk = load_compact(dst / "walk.npz")
    assert walk.num_frames == 132 and walk.meta["source"].endswith("walk.bvh")
