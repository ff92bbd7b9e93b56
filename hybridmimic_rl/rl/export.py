"""Export a checkpoint's actor to ONNX (normaliser baked in) plus the deployer's metadata JSON.

ONNX graph: input ``obs`` (B, actor_obs_dim) float32 — the actor observation groups
concatenated in ``obs_groups["actor"]`` order — output ``actions`` (B, num_actions), the
deterministic (mean) action.  The metadata JSON (:func:`deploy_metadata`) also goes into the
ONNX file's ``metadata_props`` under the key ``hybridmimic``.
"""

from __future__ import annotations

import contextlib
import io
import json
import logging
import os
import re
import sys
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import torch

from hybridmimic_rl.envs.variants import get_variant
from hybridmimic_rl.rl.checkpoint import CheckpointError, atomic_write_text, load_checkpoint
from hybridmimic_rl.rl.policy import DeterministicActor, actor_num_actions, actor_obs_dim, build_actor
from robots.t1 import constants as C

META_FORMAT = "hybridmimic-deploy-1"
# What torch's ONNX exporter says on a successful export and the user does not need: its logger's
# note that torchvision's ops are skipped, and a deprecation warning of torch's own pytree code.
EXPORT_CHATTER = (re.compile(r"torchvision is not installed"), re.compile(r"LeafSpec"))


def torch_policy(ckpt: dict):
    """``f(obs (B, d) np/torch) -> actions (B, a) np.float32`` — the reference the ONNX must match."""
    mod = DeterministicActor(build_actor(ckpt)).eval()

    def f(obs) -> np.ndarray:
        with torch.no_grad():
            return mod(torch.as_tensor(np.asarray(obs, dtype=np.float32))).numpy()

    return f


def deploy_metadata(ckpt: dict) -> dict:
    """Everything a deployer needs besides the ONNX weights (plain JSON), and only what the
    checkpoint's variant uses: the action scales of its action terms (no ``u_ref_scale`` without a
    ``u_ref`` action, no ``w_scale`` without a ``w`` action, no ``xdot`` scales for BeyondMimic),
    the controller gains it runs with (no ``K_tau`` for the -RTC variant, whose cost has no
    reference-torque term; the FCS contact values only for FCS variants; no controller for
    BeyondMimic). Raises :class:`CheckpointError` when the actor's input or output size is not
    that of the variant's observation / action layout."""
    infos = ckpt["infos"]
    env_cfg = infos["env_cfg"]
    variant = infos["variant"]
    spec = get_variant(variant)
    hybrid = spec.hybrid
    obs_cfg = env_cfg.get("observations", {})
    env_layout = infos.get("env_layout") or {}  # MimicEnv.layout() at training time: the source of truth
    kp = env_layout.get("K_P", (C.KP_HYBRID if hybrid else C.KP_BEYONDMIMIC).tolist())
    kd = env_layout.get("K_D", (C.KD_HYBRID if hybrid else C.KD_BEYONDMIMIC).tolist())
    frame_terms = _frame_terms(env_layout)
    layout = _action_layout(variant)
    history = int(obs_cfg.get("history", 4))
    physics_dt = float(env_cfg.get("physics_dt", C.PHYSICS_DT))
    decimation = int(env_cfg.get("decimation", C.DECIMATION))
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
        "physics_dt": physics_dt,
        "decimation": decimation,
        "policy_dt": physics_dt * decimation,
        "observation": {
            "input_name": "obs",
            "dim": actor_obs_dim(ckpt),
            "history": history,
            "history_order": "oldest_first",
            "frame_terms": frame_terms,
            "frame_dim": sum(d for _, d in frame_terms),
            "joint_pos_relative_to_default": True,
            "base_velocities_frame": "trunk",
        },
        "action": _action_meta(env_cfg.get("actions", {}), layout),
        "controller": _controller_meta(env_cfg.get("controller", {}), spec) if hybrid else None,
        "env_layout": _variant_env_layout(env_layout, spec) or None,
    }
    _check_actor_sizes(ckpt, meta, variant, layout)
    return meta


def _action_meta(act_cfg: dict, layout: list[tuple[str, int]]) -> dict:
    """The action block: layout, clip and the scales of the variant's action terms only."""
    names = {name for name, _ in layout}
    out = {
        "output_name": "actions",
        "dim": sum(d for _, d in layout),
        "layout": [[name, int(d)] for name, d in layout],
        "clip": float(act_cfg.get("clip", 100.0)),
        "joint_pos_scale": list(act_cfg.get("joint_pos_scale", C.ACTION_SCALE_BEYONDMIMIC.tolist())),
        # q_cmd = base + joint_pos_scale * a; base "default": default_joint_pos, "reference": the
        # reference joint positions of the observation's step
        "joint_pos_base": str(act_cfg.get("joint_pos_base", "default")),
    }
    if "u_ref" in names:
        out["u_ref_scale"] = float(act_cfg.get("u_ref_scale", 0.0))
    if "w" in names:
        out["w_scale"] = float(act_cfg.get("w_scale", 1.0))
        out["w_offset"] = float(act_cfg.get("w_offset", 0.0))
    if "xdot_cmd" in names:
        out["xdot_lin_scale"] = float(act_cfg.get("xdot_lin_scale", 0.0))
        out["xdot_ang_scale"] = float(act_cfg.get("xdot_ang_scale", 0.0))
        out["xdot_cmd_frame"] = "heading"
        # xdot_cmd = base + R_heading [s_lin a_lin; s_ang a_ang]; base "zero", or "reference": the
        # reference trunk's world [v; omega] of the observation's step
        out["xdot_base"] = str(act_cfg.get("xdot_base", "zero"))
    return out


def _controller_meta(ctl_cfg: dict, spec) -> dict:
    """The centroidal controller's gains of a hybrid variant: ``K_tau`` only with the
    reference-torque cost, the FCS contact values only for FCS variants."""
    out = {
        "K_vel_lin": float(ctl_cfg.get("K_vel_lin", 5.0)),
        "K_vel_ang": float(ctl_cfg.get("K_vel_ang", 10.0)),
        "K_lin": float(ctl_cfg.get("K_lin", 1e-3)),
        "K_ang": float(ctl_cfg.get("K_ang", 0.02)),
        "tau_limit": C.TORQUE_LIMIT.tolist(),
        "use_rtc": spec.reference_torque_cost,
        "fcs": spec.fixed_contact_schedule,
    }
    if spec.reference_torque_cost:
        out["K_tau"] = float(ctl_cfg.get("K_tau", 100.0))
    if spec.fixed_contact_schedule:
        out["fcs_w_contact"] = float(ctl_cfg.get("fcs_w_contact", 1.0))
        out["fcs_w_swing"] = float(ctl_cfg.get("fcs_w_swing", 0.0))
        out["fcs_contact_height"] = float(ctl_cfg.get("fcs_contact_height", 0.007))
        out["fcs_contact_speed"] = ctl_cfg.get("fcs_contact_speed")
    return out


def _variant_env_layout(env_layout: dict, spec) -> dict:
    """The training env's layout record without the gain the variant does not use (-RTC: the
    controller's ``K_tau``, recorded there as its effective 0)."""
    out = json.loads(json.dumps(env_layout))
    if not spec.reference_torque_cost and isinstance(out.get("controller"), dict):
        out["controller"].pop("K_tau", None)
    return out


def _check_actor_sizes(ckpt: dict, meta: dict, variant: str, layout: list[tuple[str, int]]) -> None:
    """The actor reads the variant's observation (history x frame) and writes its action layout."""
    if meta["action"]["dim"] != actor_num_actions(ckpt):
        raise CheckpointError(
            f"action layout {layout} of variant {variant!r} has {meta['action']['dim']} entries, "
            f"the checkpoint's actor outputs {actor_num_actions(ckpt)}"
        )
    ob = meta["observation"]
    if ob["history"] * ob["frame_dim"] != ob["dim"]:
        raise CheckpointError(
            f"the checkpoint's actor reads {ob['dim']} observations, its variant {variant!r} has "
            f"{ob['history']} frames x {ob['frame_dim']} = {ob['history'] * ob['frame_dim']}"
        )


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
    try:
        meta = deploy_metadata(ckpt)
    except CheckpointError as e:
        raise CheckpointError(f"checkpoint {ckpt_path}: {e}") from None
    actor = build_actor(ckpt)
    out = Path(out_dir) if out_dir is not None else Path(ckpt_path).parent / "exported"
    made = [p for p in (out, *out.parents) if not p.exists()]
    out.mkdir(parents=True, exist_ok=True)
    onnx_path, json_path = out / f"{name}.onnx", out / f"{name}.json"
    fresh = [p for p in (onnx_path, json_path) if not p.exists()]
    try:
        export_onnx(actor, actor_obs_dim(ckpt), onnx_path, meta)
        atomic_write_text(json_path, json.dumps(meta, indent=2))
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
    with quiet_onnx_exporter():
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
            verbose=False,  # no "[torch.onnx] ..." progress lines
        )
    model = onnx.load(str(tmp))
    entry = model.metadata_props.add()
    entry.key, entry.value = "hybridmimic", json.dumps(meta)
    onnx.save(model, str(tmp))
    os.replace(tmp, path)


@contextlib.contextmanager
def quiet_onnx_exporter() -> Iterator[None]:
    """Keep the ONNX exporter's chatter out of the user's terminal without losing real errors:
    its printed output, its ``torch.onnx`` log records and Python warnings are captured; on
    success the known chatter (:data:`EXPORT_CHATTER`) is dropped and everything else is passed on
    as it would have been; on failure everything captured goes to stderr before the error."""
    logger = logging.getLogger("torch.onnx")
    records: list[logging.LogRecord] = []
    keep = logging.Handler()
    keep.emit = records.append  # type: ignore[method-assign]
    handlers, propagate = logger.handlers[:], logger.propagate
    logger.handlers, logger.propagate = [keep], False
    printed = io.StringIO()
    failed = False
    try:
        with warnings.catch_warnings(record=True) as caught, contextlib.redirect_stdout(printed):
            try:
                yield
            except BaseException:
                failed = True
                raise
    finally:
        logger.handlers, logger.propagate = handlers, propagate

        def shown(text: str) -> bool:
            return failed or not any(c.search(text) for c in EXPORT_CHATTER)

        if printed.getvalue():
            (sys.stderr if failed else sys.stdout).write(printed.getvalue())
        for r in records:
            if shown(r.getMessage()):
                logger.handle(r)
        for w in caught:
            if shown(str(w.message)):
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)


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
