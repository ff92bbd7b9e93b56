"""Importers (CSV, GMR pickle/npz, mjlab npz, our npz), safe unpickling, resampling accuracy, CLI."""

from __future__ import annotations

import os
import pickle

import numpy as np
import pytest

from hybridmimic_rl.math.quat_np import quat_error_magnitude as quat_angle
from hybridmimic_rl.math.quat_np import quat_exp
from hybridmimic_rl.motion import MotionFormatError, clip_from_trajectory, load_clip, save_clip
from hybridmimic_rl.motion.importers import (
    UnsafePickleError,
    convert,
    import_motion,
    read_csv,
    read_gmr,
    safe_pickle_load,
)
from hybridmimic_rl.motion.importers_cli import main
from hybridmimic_rl.motion.resample import resample_trajectory, slerp
from robots.t1.constants import DEFAULT_BASE_HEIGHT, DEFAULT_JOINT_POS, JOINT_NAMES

AXIS = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
OMEGA = 1.3  # rad/s
AMP = 0.2
W = 3.0 + 0.05 * np.arange(len(JOINT_NAMES))  # rad/s per joint
Q0 = quat_exp(np.array([0.0, 0.0, 0.4]))


def root_pos(t):
    return np.stack([0.4 * t, 0.1 * np.sin(2.0 * t), DEFAULT_BASE_HEIGHT + 0.03 * np.cos(2.5 * t)], axis=1)


def root_quat(t):  # constant-rate rotation about a fixed world axis, from Q0
    from hybridmimic_rl.math.quat_np import quat_mul

    return quat_mul(quat_exp(OMEGA * t[:, None] * AXIS), Q0)


def joints(t):
    return DEFAULT_JOINT_POS + AMP * np.sin(W * t[:, None])


def joints_dot(t):
    return AMP * W * np.cos(W * t[:, None])


def xyzw(q):
    return np.concatenate([q[:, 1:], q[:, :1]], axis=1)


@pytest.fixture(scope="module")
def src30():
    t = np.arange(91) / 30.0  # 3 s at 30 fps
    return t, root_pos(t), root_quat(t), joints(t)


def test_resample_analytic(src30):
    t_in, p, q, j = src30
    pos, quat, jp = resample_trajectory(p, q, j, 30.0, 50.0)
    t = np.arange(151) / 50.0
    assert len(pos) == 151
    h = 1.0 / 30.0
    # linear interpolation error <= max|f''| h^2 / 8
    assert np.abs(jp - joints(t)).max() <= AMP * W.max() ** 2 * h**2 / 8 + 1e-12
    assert np.abs(pos - root_pos(t)).max() <= 0.1 * 4.0 * h**2 / 8 + 1e-12  # |y''| <= 0.4 dominates
    # slerp of a constant-rate rotation is exact
    assert quat_angle(quat, root_quat(t)).max() < 1e-7
    clip = clip_from_trajectory(pos, quat, jp, 50.0)
    # FD velocities of the resample vs the analytic derivative. With e = interpolation error
    # (<= f2 h^2 / 8; f2, f3 = max |2nd|, |3rd| derivative): central differences (dt = 0.02 s)
    # err by at most f3 dt^2 / 6 + e / dt, the one-sided end frames by f2 dt / 2 + 2 e / dt.
    dt, f2, f3 = 0.02, AMP * W.max() ** 2, AMP * W.max() ** 3
    e = f2 * h**2 / 8
    err = np.abs(clip.joint_vel - joints_dot(t))
    assert err[1:-1].max() <= f3 * dt**2 / 6 + e / dt
    assert err[[0, -1]].max() <= f2 * dt / 2 + 2 * e / dt
    np.testing.assert_allclose(clip.body_ang_vel_w[:, 0], np.tile(OMEGA * AXIS, (151, 1)), atol=1e-6)
    lin = np.stack([0.4 + 0 * t, 0.2 * np.cos(2 * t), -0.075 * np.sin(2.5 * t)], axis=1)
    f2, f3 = 0.4, 0.8  # root y = 0.1 sin 2t dominates
    e = f2 * h**2 / 8
    err = np.abs(clip.body_lin_vel_w[:, 0] - lin)
    assert err[1:-1].max() <= f3 * dt**2 / 6 + e / dt
    assert err[[0, -1]].max() <= f2 * dt / 2 + 2 * e / dt


def test_slerp_midpoint_and_shortest_arc():
    a = quat_exp(np.array([0.0, 0.0, 0.2]))
    b = quat_exp(np.array([0.0, 0.0, 1.0]))
    mid = slerp(a[None], -b[None], np.array([0.5]))  # -b is the same rotation: shortest arc
    assert quat_angle(mid[0], quat_exp(np.array([0.0, 0.0, 0.6]))) < 1e-12


def write_csv(path, t, p, q, j, names=JOINT_NAMES):
    order = [JOINT_NAMES.index(n) for n in names]
    rows = np.concatenate([p, xyzw(q), j[:, order]], axis=1)
    np.savetxt(path, rows, delimiter=",", fmt="%.10f")
    return path


def test_csv_importer_reorders_by_name(src30, tmp_path, capsys):
    """The swaying test trajectory floats and sinks (it is no physical motion), so its gates fail:
    without --keep-failed nothing is written (exit 1), with it the clip is written (exit 1 too)."""
    t_in, p, q, j = src30
    names = tuple(np.random.default_rng(2).permutation(JOINT_NAMES))
    path = write_csv(tmp_path / "m.csv", t_in, p, q, j, names)
    traj = read_csv(path, names, fps=30.0)
    np.testing.assert_allclose(traj.root_quat_wxyz, q, atol=1e-9)
    (tmp_path / "names.txt").write_text("\n".join(names))
    out = tmp_path / "m.npz"
    args = [str(path), str(out), "--fps", "30", "--joint-names", str(tmp_path / "names.txt")]
    assert main(args) == 1 and not out.exists()
    assert "gates failed: floor_penetration" in capsys.readouterr().err
    assert main([*args, "--keep-failed"]) == 1 and out.is_file()
    clip = load_clip(out)
    t = np.arange(151) / 50.0
    assert clip.fps == 50.0 and clip.meta["source_format"] == "csv"
    assert np.abs(clip.joint_pos - joints(t)).max() <= AMP * W.max() ** 2 / 30.0**2 / 8 + 1e-8
    assert quat_angle(clip.root_quat_w, root_quat(t)).max() < 1e-6


def test_csv_wrong_column_count(src30, tmp_path):
    t_in, p, q, j = src30
    path = write_csv(tmp_path / "w.csv", t_in, p, q, j)
    lines = path.read_text().splitlines()
    lines[2] = lines[2].rsplit(",", 1)[0]  # drop one joint on line 3
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(MotionFormatError, match=r"w.csv: line 3 has 29 columns, expected 30"):
        read_csv(path)
    out = tmp_path / "w.npz"
    assert main([str(path), str(out)]) == 2
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["w.csv"]


def test_csv_nan_and_text(src30, tmp_path):
    t_in, p, q, j = src30
    path = write_csv(tmp_path / "n.csv", t_in, p, q, j)
    lines = path.read_text().splitlines()
    cells = lines[4].split(",")
    cells[9] = "nan"
    lines[4] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(MotionFormatError, match=r"n.csv: line 5 column 10 is not finite"):
        read_csv(path)
    with pytest.raises(MotionFormatError, match=r"n.csv: line 5"):
        convert(path, tmp_path / "n.npz")
    assert not (tmp_path / "n.npz").exists()
    with pytest.raises(MotionFormatError, match=r"'fps'"):
        read_csv(path, fps=0.0)
    cells = lines[6].split(",")
    cells[3] = "abc"
    lines[4], lines[6] = lines[5], ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(MotionFormatError, match=r"n.csv: line 7: could not convert string to float: 'abc'"):
        read_csv(path)


def test_csv_unknown_joint_names(src30, tmp_path):
    t_in, p, q, j = src30
    path = write_csv(tmp_path / "u.csv", t_in, p, q, j)
    names = list(JOINT_NAMES)
    names[0] = "Neck"
    with pytest.raises(MotionFormatError, match=r"u.csv: .*unknown \['Neck'\], missing \['AAHead_yaw'\]"):
        import_motion(path, joint_names=tuple(names))


def gmr_dict(src30, names=None):
    t_in, p, q, j = src30
    d = {
        "fps": 30,
        "root_pos": p,
        "root_rot": xyzw(q),
        "dof_pos": j,
        "local_body_pos": np.zeros((len(t_in), 3, 3)),
        "link_body_list": ["pelvis", "left_foot", "right_foot"],
    }
    if names is not None:
        order = [JOINT_NAMES.index(n) for n in names]
        d["dof_pos"], d["joint_names"] = j[:, order], list(names)
    return d


@pytest.mark.parametrize("protocol", [2, 4, 5])
def test_gmr_pickle(src30, tmp_path, protocol):
    names = tuple(reversed(JOINT_NAMES))
    path = tmp_path / "g.pkl"
    path.write_bytes(pickle.dumps(gmr_dict(src30, names), protocol=protocol))
    traj = read_gmr(path)
    assert traj.fps == 30.0 and traj.joint_names == names
    np.testing.assert_allclose(traj.root_quat_wxyz, src30[2], atol=1e-12)
    clip = import_motion(path)
    np.testing.assert_allclose(clip.joint_pos[0], src30[3][0], atol=1e-12)
    np.testing.assert_allclose(
        clip.joint_pos[5], joints(np.array([0.1]))[0], atol=AMP * W.max() ** 2 / 900 / 8
    )


def test_gmr_npz_and_missing_field(src30, tmp_path):
    d = gmr_dict(src30)
    d.pop("link_body_list")
    np.savez(tmp_path / "g.npz", **d)
    clip = import_motion(tmp_path / "g.npz")
    assert clip.meta["source_format"] == "gmr" and clip.num_frames == 151
    d["root_rot"] = 2.0 * d["root_rot"]  # not unit: wrong layout or units
    np.savez(tmp_path / "g3.npz", **d)
    with pytest.raises(MotionFormatError, match="g3.npz: resample_trajectory: root_quat frame 0 has norm 2"):
        import_motion(tmp_path / "g3.npz")
    d.pop("dof_pos")
    path = tmp_path / "g2.pkl"
    path.write_bytes(pickle.dumps(d))
    with pytest.raises(MotionFormatError, match="g2.pkl: missing field 'dof_pos'"):
        read_gmr(path)


class _Evil:
    def __init__(self, cmd):
        self.cmd = cmd

    def __reduce__(self):
        return (os.system, (self.cmd,))


class _EvalEvil:
    def __reduce__(self):
        return (eval, ("__import__('os').system('true')",))


def test_malicious_pickle_refused(tmp_path):
    marker = tmp_path / "pwned"
    path = tmp_path / "evil.pkl"
    path.write_bytes(pickle.dumps({"fps": 30, "root_pos": _Evil(f"touch {marker}")}))
    with pytest.raises(UnsafePickleError, match=r"evil.pkl: refused to unpickle.*system is not allowed"):
        safe_pickle_load(path)
    with pytest.raises(UnsafePickleError):
        convert(path, tmp_path / "out.npz")
    path.write_bytes(pickle.dumps(_EvalEvil()))
    with pytest.raises(UnsafePickleError, match="builtins.eval"):
        safe_pickle_load(path)
    assert not marker.exists() and not (tmp_path / "out.npz").exists()


def test_truncated_pickle(src30, tmp_path):
    raw = pickle.dumps(gmr_dict(src30))
    path = tmp_path / "t.pkl"
    path.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(MotionFormatError, match="t.pkl: not a readable pickle"):
        read_gmr(path)


def test_mjlab_npz(src30, tmp_path):
    t_in, p, q, j = src30
    ref = clip_from_trajectory(p, q, j, 30.0)
    np.savez(
        tmp_path / "mj.npz",
        fps=np.array([30]),
        joint_pos=ref.joint_pos,
        joint_vel=ref.joint_vel,
        body_pos_w=ref.body_pos_w,
        body_quat_w=ref.body_quat_w,
        body_lin_vel_w=ref.body_lin_vel_w,
        body_ang_vel_w=ref.body_ang_vel_w,
    )
    clip = import_motion(tmp_path / "mj.npz", fps_out=30.0)
    assert clip.meta["source_format"] == "mjlab_npz"
    np.testing.assert_allclose(clip.body_pos_w, ref.body_pos_w, atol=1e-12)
    np.testing.assert_allclose(clip.body_lin_vel_w, ref.body_lin_vel_w, atol=1e-9)


def test_our_npz_and_resample(src30, tmp_path):
    t_in, p, q, j = src30
    ref = clip_from_trajectory(p, q, j, 30.0, meta={"name": "x"})
    path = save_clip(ref, tmp_path / "ours.npz")
    same = import_motion(path, fps_out=30.0)
    np.testing.assert_array_equal(same.body_pos_w, ref.body_pos_w)
    up = import_motion(path)  # 50 Hz
    assert up.fps == 50.0 and up.meta["resampled_from_fps"] == 30.0 and up.meta["name"] == "x"
    np.testing.assert_allclose(up.joint_pos[::5], ref.joint_pos[::3], atol=1e-12)  # common instants
