"""ONNX export: actions match the torch policy to 1e-5 on real observations; metadata round-trips."""

from __future__ import annotations

import json

import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch
from support import make_sway_clip, train_tiny

from hybridmimic_rl.rl.checkpoint import load_checkpoint
from hybridmimic_rl.rl.export import actor_obs_dim, export_checkpoint, load_metadata, torch_policy
from robots.t1 import constants as C


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    d = tmp_path_factory.mktemp("export")
    clip = make_sway_clip(d / "sway.npz")
    r = train_tiny(d, clip)
    ck_path = d / "run" / "model_2.pt"
    onnx_path, meta_path = export_checkpoint(ck_path, d / "exported")
    return r, ck_path, onnx_path, meta_path


def test_onnx_matches_torch_policy(exported):
    r, ck_path, onnx_path, _ = exported
    ck = load_checkpoint(ck_path)
    f = torch_policy(ck)
    # Real observations from the env, plus perturbed copies (batch > 1 exercises the dynamic axis).
    obs = r.env.get_observations()["policy"].numpy()
    gen = np.random.default_rng(0)
    noisy = np.repeat(obs, 8, axis=0) + 0.1 * gen.standard_normal((16, obs.shape[1]))
    batch = np.concatenate([obs, noisy]).astype(np.float32)
    sess = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    y_onnx = sess.run(["actions"], {"obs": batch})[0]
    y_torch = f(batch)
    assert y_onnx.shape == (18, 54)
    np.testing.assert_allclose(y_onnx, y_torch, rtol=0, atol=1e-5)
    # ... and the torch reference is the runner's own deterministic actor (normaliser baked in).
    r.alg.actor.eval()
    with torch.no_grad():
        from tensordict import TensorDict

        td = TensorDict({"policy": torch.from_numpy(batch)}, batch_size=[18])
        y_runner = r.alg.actor(td).numpy()
    np.testing.assert_allclose(y_torch, y_runner, rtol=0, atol=1e-6)


def test_metadata_round_trip(exported):
    r, ck_path, onnx_path, meta_path = exported
    meta = load_metadata(meta_path)
    embedded = {p.key: p.value for p in onnx.load(str(onnx_path)).metadata_props}
    assert json.loads(embedded["hybridmimic"]) == meta
    layout = r.env.layout()
    assert meta["joint_names"] == list(C.JOINT_NAMES)
    np.testing.assert_allclose(meta["kp"], layout["K_P"])
    np.testing.assert_allclose(meta["kd"], layout["K_D"])
    np.testing.assert_allclose(meta["default_joint_pos"], C.DEFAULT_JOINT_POS)
    assert meta["variant"] == "hybrid" and meta["decimation"] == 10 and meta["physics_dt"] == 0.002
    assert meta["observation"]["dim"] == actor_obs_dim(load_checkpoint(ck_path)) == 4 * 98
    assert meta["observation"]["history"] == layout["observations"]["policy"]["history"] == 4
    frame = layout["observations"]["policy"]["frame"]
    i = 0
    for name, d in meta["observation"]["frame_terms"]:
        assert frame[name] == [i, i + d]
        i += d
    i = 0
    for name, d in meta["action"]["layout"]:
        assert layout["actions"][name]["start"] == i and layout["actions"][name]["stop"] == i + d
        i += d
    assert i == meta["action"]["dim"] == layout["num_actions"]
    np.testing.assert_allclose(
        meta["action"]["joint_pos_scale"], layout["actions"]["q_cmd"]["scale"], rtol=1e-6
    )
    np.testing.assert_allclose(
        meta["action"]["u_ref_scale"] * np.array(meta["torque_limit"]),
        layout["actions"]["u_ref"]["scale"],
        rtol=1e-6,
    )
    c = meta["controller"]
    assert (c["K_vel_lin"], c["K_vel_ang"], c["K_tau"], c["K_lin"], c["K_ang"]) == (
        5.0,
        10.0,
        100.0,
        1e-3,
        0.02,
    )
    assert c["use_rtc"] and not c["fcs"]


def test_metadata_errors_name_the_file(tmp_path):
    p = tmp_path / "m.json"
    p.write_text("{broken")
    with pytest.raises(ValueError, match="m.json cannot be read"):
        load_metadata(p)
    p.write_text(json.dumps({"format": "hybridmimic-deploy-1"}))
    with pytest.raises(ValueError, match="lacks 'joint_names'"):
        load_metadata(p)


def test_fcs_rtc_has_29_actions_end_to_end(tmp_path, sway_clip_path):
    """HybridMimic+FCS-RTC (Sec. V (iv)): no reference-torque cost, so no u_ref action: 23 joint
    targets + 6 centroidal velocities in the env, the ONNX export, its metadata and the deploy loop."""
    from hybridmimic_rl.eval.deploy import DeployCfg, run_deploy
    from hybridmimic_rl.motion.library import load_motion

    r = train_tiny(tmp_path, sway_clip_path, task="T1-Walk-Hybrid-FCS-RTC", iters=1)
    assert r.env.num_actions == 29 and r.alg.get_policy().output_std.shape[-1] == 29
    onnx_path, meta_path = export_checkpoint(tmp_path / "run" / "model_1.pt", tmp_path / "exported")
    meta = load_metadata(meta_path)
    assert meta["action"]["dim"] == 29 and [k for k, _ in meta["action"]["layout"]] == ["q_cmd", "xdot_cmd"]
    assert meta["controller"]["use_rtc"] is False and meta["controller"]["fcs"] is True
    sess = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    assert sess.get_outputs()[0].shape[-1] == 29
    res = run_deploy(onnx_path, meta_path, load_motion(sway_clip_path), DeployCfg(steps=5))
    assert np.isfinite(res.base.pos).all() and np.allclose(res.logs["u_ref"], 0.0)
