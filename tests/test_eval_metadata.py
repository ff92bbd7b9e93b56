"""The deploy metadata holds exactly what its variant uses (issue 26), and the deploy loop runs
from it: FCS-RTC (29 actions, no reference-torque cost) has no ``u_ref_scale`` and no ``K_tau``,
and its controller is the -RTC one (checked against ``centroidal_np`` with ``use_rtc=False``).

The checkpoints of the other variants are the tiny Hybrid checkpoint relabelled: its actor's
output layer cut to the variant's action terms (rows of the Hybrid layout ``q_cmd | u_ref | w |
xdot_cmd``), so each has the action size of its variant and loads like a trained one.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch

from hybridmimic_rl.control import CentroidalParams, ControllerCommand, centroidal_np, controller_inputs_mjc
from hybridmimic_rl.envs.actions import action_slices, action_terms
from hybridmimic_rl.envs.variants import VARIANTS
from hybridmimic_rl.eval.deploy import DeployCfg, run_deploy
from hybridmimic_rl.eval.deploy_io import controller_params
from hybridmimic_rl.motion import load_clip
from hybridmimic_rl.rl.checkpoint import CheckpointError, atomic_torch_save, load_checkpoint
from hybridmimic_rl.rl.export import deploy_metadata, export_checkpoint, load_metadata

SUFFIX = {v.name: v.task_suffix for v in VARIANTS.values()}
STEPS = 10


def relabel(ckpt: dict, variant: str) -> dict:
    """The Hybrid checkpoint as one of ``variant``: task id, variant and the actor's outputs."""
    out = copy.deepcopy(ckpt)
    out["infos"]["variant"] = variant
    out["infos"]["task_id"] = f"T1-Walk-{SUFFIX[variant]}"
    src = action_slices("hybrid")
    rows = torch.cat([torch.arange(src[name].start, src[name].stop) for name, _ in action_terms(variant)])
    sd = out["actor_state_dict"]
    last = max(int(k.split(".")[1]) for k in sd if k.startswith("mlp.") and k.endswith(".weight"))
    for key in (f"mlp.{last}.weight", f"mlp.{last}.bias", "distribution.std_param"):
        sd[key] = sd[key][rows].clone()
    return out


@pytest.fixture(scope="module")
def hybrid_ckpt(tiny_checkpoint) -> dict:
    return load_checkpoint(tiny_checkpoint)


# (variant, action keys beyond ACTION_BASE, controller keys beyond CONTROLLER_BASE or None)
EXPECTED = [
    ("beyondmimic", set(), None),
    ("hybrid", {"u_ref_scale", "w_scale", "w_offset", "xdot_lin_scale", "xdot_ang_scale", "xdot_cmd_frame",
                "xdot_base"},
     {"K_tau"}),
    ("hybrid_fcs", {"u_ref_scale", "xdot_lin_scale", "xdot_ang_scale", "xdot_cmd_frame", "xdot_base"},
     {"K_tau", "fcs_w_contact", "fcs_w_swing", "fcs_contact_height", "fcs_contact_speed"}),
    ("hybrid_fcs_rtc", {"xdot_lin_scale", "xdot_ang_scale", "xdot_cmd_frame", "xdot_base"},
     {"fcs_w_contact", "fcs_w_swing", "fcs_contact_height", "fcs_contact_speed"}),
]  # fmt: skip
ACTION_BASE = {"output_name", "dim", "layout", "clip", "joint_pos_scale", "joint_pos_base"}
CONTROLLER_BASE = {"K_vel_lin", "K_vel_ang", "K_lin", "K_ang", "tau_limit", "use_rtc", "fcs"}


@pytest.mark.parametrize(("variant", "action", "controller"), EXPECTED, ids=[e[0] for e in EXPECTED])
def test_metadata_holds_only_what_the_variant_uses(hybrid_ckpt, variant, action, controller):
    ck = hybrid_ckpt if variant == "hybrid" else relabel(hybrid_ckpt, variant)
    meta = deploy_metadata(ck)
    assert set(meta["action"]) == ACTION_BASE | action
    assert [name for name, _ in meta["action"]["layout"]] == [name for name, _ in action_terms(variant)]
    if controller is None:
        assert meta["controller"] is None
    else:
        assert set(meta["controller"]) == CONTROLLER_BASE | controller
        assert meta["controller"]["use_rtc"] is ("K_tau" in controller)
    has_k_tau = "K_tau" in (meta["env_layout"].get("controller") or {})
    assert has_k_tau == (controller is not None and "K_tau" in controller)  # the layout record too


def test_fcs_rtc_export_runs_in_the_deploy_loop_as_the_rtc_controller(hybrid_ckpt, tmp_path, sway_clip_path):
    """A real FCS-RTC export (ONNX + JSON without u_ref_scale / K_tau): the loop runs it, w follows
    the FCS schedule, u_ref is 0, and u_FF is the controller without the reference-torque cost."""
    path = atomic_torch_save(relabel(hybrid_ckpt, "hybrid_fcs_rtc"), tmp_path / "rtc.pt")
    onnx_path, meta_path = export_checkpoint(path, tmp_path / "exported")
    meta = load_metadata(meta_path)
    assert "u_ref_scale" not in meta["action"] and "K_tau" not in meta["controller"]
    assert controller_params(meta) == CentroidalParams(use_rtc=False, K_tau=0.0)
    clip = load_clip(sway_clip_path)
    res = run_deploy(onnx_path, meta_path, clip, DeployCfg(steps=STEPS, record_physics=True))
    ph = res.physics
    assert res.logs["action"].shape == (STEPS, 29) and np.isfinite(res.base.pos).all()
    np.testing.assert_array_equal(ph["u_ref"], 0.0)
    np.testing.assert_array_equal(ph["w"], meta["controller"]["fcs_w_contact"])  # the sway clip: feet down
    import mujoco

    from robots.t1.constants import T1_XML

    model = mujoco.MjModel.from_xml_path(str(T1_XML))
    data = mujoco.MjData(model)
    rtc, full = CentroidalParams(use_rtc=False), CentroidalParams()
    for t in (0, 41, 99):  # every physics step is a 500 Hz tick
        data.qpos[:], data.qvel[:] = ph["qpos"][t], ph["qvel"][t]
        mujoco.mj_forward(model, data)
        state = controller_inputs_mjc(model, data)
        cmd = ControllerCommand.from_dict({k: v[t] for k, v in ph.items()})
        np.testing.assert_allclose(ph["u_ff"][t], centroidal_np(state, cmd, rtc).u_ff, atol=1e-8)
    cmd = ControllerCommand.from_dict({**{k: v[41] for k, v in ph.items()}, "u_ref": np.full(23, 5.0)})
    data.qpos[:], data.qvel[:] = ph["qpos"][41], ph["qvel"][41]
    mujoco.mj_forward(model, data)
    state = controller_inputs_mjc(model, data)  # a u_ref would move the full controller, not -RTC
    assert np.abs(centroidal_np(state, cmd, full).u_ff - centroidal_np(state, cmd, rtc).u_ff).max() > 1e-3


def test_actor_sizes_other_than_the_variants_are_refused(hybrid_ckpt):
    wrong = copy.deepcopy(hybrid_ckpt)
    wrong["infos"]["variant"] = "hybrid_fcs_rtc"  # 54 outputs under a 29-action variant
    with pytest.raises(CheckpointError, match="'hybrid_fcs_rtc' has 29 entries, the checkpoint's actor"):
        deploy_metadata(wrong)
    wrong = copy.deepcopy(hybrid_ckpt)
    wrong["infos"]["env_cfg"]["observations"]["history"] = 3  # 392 inputs are 4 frames of 98
    with pytest.raises(CheckpointError, match="reads 392 observations, its variant 'hybrid' has 3 frames"):
        deploy_metadata(wrong)


def test_the_onnx_exporters_chatter_stays_out_and_its_errors_do_not(tiny_checkpoint, tmp_path):
    """``export.py`` prints its two result lines only (no torchvision notes, no ``[torch.onnx]``
    progress, no pytree deprecation warning); an export that fails shows what the exporter said."""
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    env = {"PYTHONPATH": str(root), "CUDA_VISIBLE_DEVICES": "", "PATH": "/usr/bin:/bin"}
    cmd = [sys.executable, str(root / "export.py"), "--checkpoint", str(tiny_checkpoint)]
    cmd += ["--out", str(tmp_path)]
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    out = r.stdout.splitlines()
    assert r.stderr == "" and len(out) == 2 and out[0].startswith("exported "), r.stdout + r.stderr
    fail = (
        "import logging, sys, torch\n"
        "from hybridmimic_rl.rl import export as X\n"
        "def broken(*a, **k):\n"
        "    log = logging.getLogger('torch.onnx._internal.exporter._registration')\n"
        "    log.warning('torchvision is not installed')\n"
        "    print('[torch.onnx] Run decompositions...')\n"
        "    raise RuntimeError('the exporter broke')\n"
        "torch.onnx.export = broken\n"
        f"X.export_checkpoint({str(tiny_checkpoint)!r}, {str(tmp_path / 'f')!r})\n"
    )
    r = subprocess.run([sys.executable, "-c", fail], env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 1 and "RuntimeError: the exporter broke" in r.stderr
    assert "[torch.onnx] Run decompositions..." in r.stderr and "torchvision is not installed" in r.stderr
    assert not (tmp_path / "f").exists()  # the failed export left no folder
