"""BVH parsing / FK and CMU -> T1 retargeting (files read from /work/shared/mocap/cmu, not copied)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hybridmimic_rl.motion import quality as Q
from hybridmimic_rl.motion.bvh import BVHError, forward_kinematics, parse_bvh
from hybridmimic_rl.motion.retarget import BVH_TO_M, main, retarget_bvh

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
    assert clip.fps == 50.0
    assert clip.joint_pos.shape[0] == int(np.floor((frames - 2) / 120.0 * 50.0 + 1e-9)) + 1
    res = Q.run_gates(_qpos(clip), clip.fps, clip.contact, zmp=False, alternate=name == "07_01")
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


def test_cli_writes_a_loadable_clip(tmp_path):
    from hybridmimic_rl.motion.clip import load_clip

    out = tmp_path / "run.npz"
    assert main([str(CMU / "09_01.bvh"), str(out), "--fps", "30"]) == 0
    clip = load_clip(out)
    assert clip.fps == 30.0 and clip.joint_pos.shape[0] == int(np.floor(147 / 120.0 * 30.0 + 1e-9)) + 1
