"""Export a checkpoint's actor to ONNX (normaliser baked in) plus the deployer's metadata JSON.

ONNX graph: input ``obs`` (B, actor_obs_dim) float32 — the actor observation groups
concatenated in ``obs_groups["actor"]`` order — output ``actions`` (B, num_actions), the
deterministic (mean) action.  The metadata JSON (:func:`deploy_metadata`) also goes into the
ONNX file's ``metadata_props`` under the key ``hybridmimic``.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import torch

from hybridmimic_rl.envs.variants import get_variant
from hybridmimic_rl.rl.checkpoint import CheckpointError, load_checkpoint
from hybridmimic_rl.rl.policy import DeterministicActor, actor_num_actions, actor_obs_dim, build_actor
from robots.t1 import constants as C

META_FORMAT = "hybridmimic-deploy-1"


def torch_policy(ckpt: dict):
    """``f(obs (B, d) np/torch) -> actions (B, a) np.float32`` — the reference the ONNX must match."""
    mod = DeterministicActor(build_actor(ckpt)).eval()

    def f(obs) -> np.ndarray:
        with torch.no_grad():
            return mod(torch.as_tensor(np.asarray(obs, dtype=np.float32))).numpy()

    return f


def deploy_metadata(ckpt: dict) -> dict:
    """Everything a deployer needs besides the ONNX weights (plain JSON)."""
    infos = ckpt["infos"]
    env_cfg = infos["env_cfg"]
    variant = infos["variant"]
    spec = get_variant(variant)
    hybrid = spec.hybrid
    obs_cfg = env_cfg.get("observations", {})
    act_cfg = env_cfg.get("actions", {})
    ctl_cfg = env_cfg.get("controller", {})
    env_layout = infos.get("env_layout") or {}  # MimicEnv.layout() at training time: the source of truth
    kp = env_layout.get("K_P", (C.KP_HYBRID if hybrid else C.KP_BEYONDMIMIC).tolist())
    kd = env_layout.get("K_D", (C.KD_HYBRID if hybrid else C.KD_BEYONDMIMIC).tolist())
    frame_terms = _frame_terms(env_layout)
    layout = _action_layout(variant)
    meta = {
        "format": META_FORMAT,
        "task_id": infos["task_id"],
        "variant": variant,
        "iteration": int(ckpt["iter"]),
        "joint_names": list(C.JOINT_NAMES),
        "body_names": list(C.BODY_NAMES),
        "foot_sites": list(C.FOOT_SITES),
        "kp": kp,
        "kd": kd,
        "default_joint_pos": C.DEFAULT_JOINT_POS.tolist(),
        "default_qpos": C.DEFAULT_QPOS.tolist(),
        "torque_limit": C.TORQUE_LIMIT.tolist(),
        "physics_dt": float(env_cfg.get("physics_dt", C.PHYSICS_DT)),
        "decimation": int(env_cfg.get("decimation", C.DECIMATION)),
        "policy_dt": float(env_cfg.get("physics_dt", C.PHYSICS_DT))
        * int(env_cfg.get("decimation", C.DECIMATION)),
        "observation": {
            "input_name": "obs",
            "dim": actor_obs_dim(ckpt),
            "history": int(obs_cfg.get("history", 4)),
            "history_order": "oldest_first",
            "frame_terms": frame_terms,
            "frame_dim": sum(d for _, d in frame_terms),
            "joint_pos_relative_to_default": True,
            "base_velocities_frame": "trunk",
        },
        "action": {
            "output_name": "actions",
            "dim": sum(d for _, d in layout),
            "layout": [[name, int(d)] for name, d in layout],
            "clip": float(act_cfg.get("clip", 100.0)),
            "joint_pos_scale": list(act_cfg.get("joint_pos_scale", C.ACTION_SCALE_BEYONDMIMIC.tolist())),
            "u_ref_scale": float(act_cfg.get("u_ref_scale", 0.0)),
            "w_scale": float(act_cfg.get("w_scale", 1.0)),
            "w_offset": float(act_cfg.get("w_offset", 0.0)),
            "xdot_lin_scale": float(act_cfg.get("xdot_lin_scale", 0.0)),
            "xdot_ang_scale": float(act_cfg.get("xdot_ang_scale", 0.0)),
            "xdot_cmd_frame": "heading",
        },
        "controller": None,
        "env_layout": env_layout or None,
    }
    if hybrid:
        meta["controller"] = {
            "K_vel_lin": float(ctl_cfg.get("K_vel_lin", 5.0)),
            "K_vel_ang": float(ctl_cfg.get("K_vel_ang", 10.0)),
            "K_tau": float(ctl_cfg.get("K_tau", 100.0)),
            "K_lin": float(ctl_cfg.get("K_lin", 1e-3)),
            "K_ang": float(ctl_cfg.get("K_ang", 0.02)),
            "tau_limit": C.TORQUE_LIMIT.tolist(),
            "use_rtc": spec.reference_torque_cost,
            "fcs": spec.fixed_contact_schedule,
            "fcs_w_contact": float(ctl_cfg.get("fcs_w_contact", 1.0)),
            "fcs_w_swing": float(ctl_cfg.get("fcs_w_swing", 0.0)),
            "fcs_contact_height": float(ctl_cfg.get("fcs_contact_height", 0.007)),
            "fcs_contact_speed": ctl_cfg.get("fcs_contact_speed"),
        }
    if meta["action"]["dim"] != actor_num_actions(ckpt):
        raise CheckpointError(
            f"action layout {layout} of variant {variant!r} has {meta['action']['dim']} entries, "
            f"the checkpoint's actor outputs {actor_num_actions(ckpt)}"
        )
    return meta


def _frame_terms(env_layout: dict) -> list[list]:
    """``[[term, size], ...]`` of the actor frame: the training env's layout (its observation
    config), else the default ``PolicyObsCfg`` (checkpoints written before layouts were stored)."""
    frame = (env_layout.get("observations") or {}).get("policy", {}).get("frame")
    if frame:
        return [[str(k), int(b) - int(a)] for k, (a, b) in frame.items()]
    from hybridmimic_rl.envs.config import PolicyObsCfg
    from hybridmimic_rl.envs.terms import ObsTerm, terms_of

    return [[k, int(t.dim)] for k, t in terms_of(PolicyObsCfg(), ObsTerm).items()]


def _action_layout(variant: str) -> list[tuple[str, int]]:
    """The env's action layout for a variant (read from ``hybridmimic_rl.envs.actions``)."""
    from hybridmimic_rl.envs import actions as A

    return [(str(k), int(d)) for k, d in A.action_terms(variant)]


def export_checkpoint(
    ckpt_path: str | Path, out_dir: str | Path | None = None, name: str = "policy"
) -> tuple[Path, Path]:
    """Write ``<out_dir>/<name>.onnx`` and ``<name>.json``; out_dir defaults to
    ``<checkpoint dir>/exported``. The checkpoint is validated (:class:`CheckpointError`) before
    the folder is made; a failed write removes its temporary files and a folder it made."""
    ckpt = load_checkpoint(ckpt_path)
    meta = deploy_metadata(ckpt)
    actor = build_actor(ckpt)
    out = Path(out_dir) if out_dir is not None else Path(ckpt_path).parent / "exported"
    made = [p for p in (out, *out.parents) if not p.exists()]
    out.mkdir(parents=True, exist_ok=True)
    onnx_path, json_path = out / f"{name}.onnx", out / f"{name}.json"
    fresh = [p for p in (onnx_path, json_path) if not p.exists()]
    try:
        export_onnx(actor, actor_obs_dim(ckpt), onnx_path, meta)
        _atomic_write_text(json_path, json.dumps(meta, indent=2))
    except BaseException:
        for path in (onnx_path, json_path):
            path.with_name(path.name + ".tmp").unlink(missing_ok=True)
        for path in fresh:  # a file this call wrote before the failure: no half-made export
            path.unlink(missing_ok=True)
        for folder in made:  # innermost first; only the ones this call made, only when empty
            if folder.is_dir() and not any(folder.iterdir()):
                folder.rmdir()
        raise
    return onnx_path, json_path


def export_onnx(actor: torch.nn.Module, obs_dim: int, path: Path, meta: dict[str, Any]) -> None:
    import onnx

    mod = DeterministicActor(actor).eval().cpu()
    tmp = path.with_name(path.name + ".tmp")
    batch = torch.export.Dim("batch", min=1, max=1 << 16)
    torch.onnx.export(
        mod,
        (torch.zeros(2, obs_dim),),
        str(tmp),
        input_names=["obs"],
        output_names=["actions"],
        opset_version=18,
        dynamo=True,
        external_data=False,
        dynamic_shapes=({0: batch},),
    )
    model = onnx.load(str(tmp))
    entry = model.metadata_props.add()
    entry.key, entry.value = "hybridmimic", json.dumps(meta)
    onnx.save(model, str(tmp))
    os.replace(tmp, path)


def _atomic_write_text(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def load_metadata(path: str | Path) -> dict:
    """Read and validate a deploy metadata JSON (errors name the file and the missing key)."""
    path = Path(path)
    try:
        meta = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise ValueError(f"deploy metadata {path} cannot be read: {e}") from e
    if meta.get("format") != META_FORMAT:
        raise ValueError(f"deploy metadata {path}: format {meta.get('format')!r}, expected {META_FORMAT!r}")
    for key in (
        "joint_names",
        "kp",
        "kd",
        "default_joint_pos",
        "observation",
        "action",
        "variant",
        "decimation",
    ):
        if key not in meta:
            raise ValueError(f"deploy metadata {path} lacks {key!r}")
    return meta
