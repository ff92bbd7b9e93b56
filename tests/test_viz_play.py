"""play.py: an .rrd with robot, reference ghost, base path, GRF vs F*, contact and knee torques."""

from __future__ import annotations

import numpy as np
import pytest
import rerun as rr
from support import make_sway_clip, train_tiny

from hybridmimic_rl.rl.checkpoint import CheckpointError
from hybridmimic_rl.rl.play_cli import main as play_main
from hybridmimic_rl.rl.play_cli import run_play
from hybridmimic_rl.viz import rerun_log as V
from robots.t1 import constants as C


@pytest.fixture(scope="module")
def ckpt(tmp_path_factory):
    d = tmp_path_factory.mktemp("play")
    train_tiny(d, make_sway_clip(d / "sway.npz"))
    return d / "run" / "model_2.pt"


def test_play_writes_rrd_with_all_entities(ckpt, tmp_path):
    out = tmp_path / "play.rrd"
    res = run_play(str(ckpt), steps=12, out=str(out), device="cpu")
    assert res["task"] == "T1-Walk-Hybrid-Play" and res["steps"] == 12 and out.is_file()
    assert np.isfinite(res["mean_reward"]) and np.isfinite(res["mean_base_pos_error"])
    paths = V.recorded_entity_paths(out)
    expected = {
        "/world/robot/Trunk",
        "/world/robot/Trunk/geom_0",
        "/world/robot/skeleton",
        "/world/reference/Trunk",
        "/world/reference/left_foot_link/geom_0",
        "/world/reference/skeleton",
        "/world/base_traj",
        "/world/ref_traj",
    }
    expected |= {f"/world/robot/{b}" for b in C.BODY_NAMES}
    for f in ("left", "right"):
        expected |= {
            f"/plots/grf/{f}/sim",
            f"/plots/grf/{f}/F_star",
            f"/plots/contact/{f}/sigmoid_w",
            f"/plots/contact/{f}/sim",
            f"/plots/knee/{f}/u_ff",
            f"/plots/knee/{f}/u_ref",
            f"/plots/knee/{f}/u",
        }
    expected |= {f"/plots/base/{ax}/{k}" for ax in "xyz" for k in ("sim", "ref")}
    missing = expected - paths
    assert not missing, sorted(missing)


def test_play_cli_rejects_foreign_task(ckpt, tmp_path, capsys):
    assert (
        play_main(
            [
                "--checkpoint",
                str(ckpt),
                "--task",
                "T1-Walk-BeyondMimic-Play",
                "--out",
                str(tmp_path / "x.rrd"),
                "--steps",
                "2",
            ]
        )
        == 2
    )
    assert "variant 'hybrid'" in capsys.readouterr().err  # one line on stderr (issue 20)
    with pytest.raises(CheckpointError, match="not found"):
        run_play(str(tmp_path / "nope.pt"), steps=1, out=str(tmp_path / "y.rrd"))


def test_capsule_geometry_matches_mujoco_convention(tmp_path):
    """A MuJoCo capsule (centred, half-length size[1]) becomes a rerun capsule starting at one end."""
    import mujoco

    m = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body name='b'><freejoint/>"
        "<geom type='capsule' size='0.05 0.2' pos='0 0 0.3' euler='0 90 0'/></body></worldbody></mujoco>"
    )
    (g,) = V.geoms_from_model(m)
    assert g.kind == "capsule" and g.size[:2] == pytest.approx((0.05, 0.2))
    rec = rr.RecordingStream("t")
    rec.save(str(tmp_path / "c.rrd"))
    V.log_body_geoms(rec, "world/robot", [g])
    rec.flush()
    from rerun.chunk import RrdReader

    (chunk,) = [
        c for c in RrdReader(str(tmp_path / "c.rrd")).stream() if c.entity_path == "/world/robot/b/geom_0"
    ]
    batch = chunk.to_record_batch()
    start = np.array(batch.column("Capsules3D:translations").to_pylist()[0][0])
    np.testing.assert_allclose(start, [-0.2, 0.0, 0.3], atol=1e-6)  # euler y 90: the axis lies along world x
    assert batch.column("Capsules3D:lengths").to_pylist()[0][0] == pytest.approx(0.4)
