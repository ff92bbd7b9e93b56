"""Checkpoints: atomic writes, ``weights_only=True`` loading, and validation of their metadata.

A checkpoint is a dict of tensors and plain values only (it loads with ``torch.load(...,
weights_only=True)``)::

    actor_state_dict, critic_state_dict, optimizer_state_dict   # rsl-rl PPO.save()
    iter            # number of completed iterations (= index of the next one)
    infos = {format, task_id, variant, env_cfg (JSON dict), agent_cfg (JSON dict),
             tot_timesteps, tot_time, env_layout, ext_modules (train.py ext=, [] if none)}

A **policy-only** checkpoint (:func:`policy_only`, the files under ``models/``) is the same dict
without ``optimizer_state_dict`` and with ``infos["policy_only"] = True``, ``infos["learning_rate"]``
(the adaptive rate PPO had reached) and ``infos["source_sha256"]`` (the full checkpoint it was
cut from): weights and observation normalisers only, a third of the size. It plays, exports and
evaluates like the full file; ``resume=`` continues it with a fresh optimiser at the stored
iteration count, step/time totals and learning rate (``HybridRunner.load``).

Configs are stored as JSON-able dicts (never pickled objects). :func:`load_checkpoint` refuses, with
one line naming the file: a missing, empty, truncated or non-torch file; one holding other pickled
objects (never unpickled, and no advice to load it with ``weights_only=False``); one without our
keys; one whose MLP weights do not have the hidden sizes its own ``agent_cfg`` names.
"""

from __future__ import annotations

import hashlib
import os
import pickle
import re
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch

CKPT_FORMAT = "hybridmimic-ckpt-1"
_REQUIRED = ("actor_state_dict", "critic_state_dict", "optimizer_state_dict", "iter", "infos")
_REQUIRED_INFOS = ("format", "task_id", "variant", "env_cfg", "agent_cfg")


class CheckpointError(RuntimeError):
    """A checkpoint file is missing, unreadable, incomplete, or belongs to another task/variant."""


def atomic_torch_save(obj: Any, path: str | Path) -> Path:
    """``torch.save`` to ``path.tmp`` in the same folder, fsync, then ``os.replace`` onto ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "wb") as f:
            torch.save(obj, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write ``path.tmp`` in the same folder, then ``os.replace`` it onto ``path`` (a reader sees
    the old file or the new one, never half of one)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def remove_partial_checkpoints(folder: str | Path) -> list[Path]:
    """Delete the ``model_*.pt.tmp`` files in ``folder``: what :func:`atomic_torch_save` leaves when
    its process is killed mid-write (the complete file only ever appears by ``os.replace``).
    Returns the removed paths; a missing folder has none."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    removed = []
    for tmp in sorted(folder.glob("model_*.pt.tmp")):
        if tmp.is_file():
            tmp.unlink(missing_ok=True)
            removed.append(tmp)
    return removed


def make_infos(task_id: str, variant: str, env_cfg: dict, agent_cfg: dict, **extra: Any) -> dict:
    return {
        "format": CKPT_FORMAT,
        "task_id": task_id,
        "variant": variant,
        "env_cfg": env_cfg,
        "agent_cfg": agent_cfg,
        **extra,
    }


def load_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> dict:
    """Load and validate a checkpoint (``weights_only=True``); errors name the file and the problem.

    A file that is not a torch file, is truncated, holds pickled objects other than tensors and
    plain data (never unpickled: nothing in it runs), lacks our keys or whose network weights do
    not match its own network config is refused with one :class:`CheckpointError` line."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint not found: {path}")
    _check_container(path)
    try:
        with warnings.catch_warnings(record=True) as caught:  # torch's warnings about refused files
            warnings.simplefilter("always")
            ckpt = torch.load(path, map_location=map_location, weights_only=True)
    except pickle.UnpicklingError as e:  # torch's weights-only unpickler refused an object
        found = re.search(r"GLOBAL (\S+)", str(e))
        what = f" ({found.group(1)})" if found else ""
        raise CheckpointError(
            f"checkpoint {path} holds objects other than tensors and plain data{what}: it is not a "
            "checkpoint of this project and was not loaded"
        ) from None
    except Exception as e:  # truncated / corrupt zip, bad tensor data
        raise CheckpointError(
            f"checkpoint {path} cannot be read (truncated, corrupt or not a checkpoint): {_first_sentence(e)}"
        ) from None
    for w in caught:  # a file that loaded: its warnings go out as usual
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    if not isinstance(ckpt, dict):
        raise CheckpointError(f"checkpoint {path} is a {type(ckpt).__name__}, not a dict")
    required = _REQUIRED
    if isinstance(ckpt.get("infos"), dict) and ckpt["infos"].get("policy_only"):
        required = tuple(k for k in _REQUIRED if k != "optimizer_state_dict")
    missing = [k for k in required if k not in ckpt]
    if missing:
        raise CheckpointError(f"checkpoint {path} lacks {missing} (not a hybridmimic-rl training checkpoint)")
    infos = ckpt["infos"]
    if not isinstance(infos, dict) or any(k not in infos for k in _REQUIRED_INFOS):
        raise CheckpointError(f"checkpoint {path}: 'infos' must hold {list(_REQUIRED_INFOS)}")
    if infos["format"] != CKPT_FORMAT:
        raise CheckpointError(f"checkpoint {path}: format {infos['format']!r}, expected {CKPT_FORMAT!r}")
    _check_weights_match_config(ckpt, path)
    return ckpt


def _check_container(path: Path) -> None:
    """Refuse a file that is neither a zip archive (``torch.save``) nor a pickle before torch reads it."""
    with open(path, "rb") as f:
        head = f.read(2)
    if not head:
        raise CheckpointError(f"checkpoint {path} cannot be read: it is empty (0 bytes)")
    if head != b"PK" and head[:1] != b"\x80":
        raise CheckpointError(
            f"checkpoint {path} cannot be read: it is not a PyTorch file (neither a zip archive nor a pickle)"
        )


def _first_sentence(err: BaseException) -> str:
    text = " ".join(str(err).split()) or type(err).__name__
    return text.split(". ")[0].rstrip(".")


def _check_weights_match_config(ckpt: dict, path: Path) -> None:
    """The hidden layer sizes of each stored MLP equal the ``hidden_dims`` its stored config names."""
    agent_cfg = ckpt["infos"]["agent_cfg"]
    for net in ("actor", "critic"):
        cfg = agent_cfg.get(net) if isinstance(agent_cfg, dict) else None
        sd = ckpt[f"{net}_state_dict"]
        if not isinstance(cfg, dict) or "hidden_dims" not in cfg or not isinstance(sd, dict):
            continue
        stored = mlp_hidden_dims(sd)
        named = [int(d) for d in cfg["hidden_dims"]]
        if stored is None or -1 in named:
            continue
        if stored != named:
            raise CheckpointError(
                f"checkpoint {path}: its {net} weights have hidden layers {stored} but its own config "
                f"(agent_cfg.{net}.hidden_dims) says {named}: the file does not match its metadata "
                "and was not loaded"
            )


def mlp_hidden_dims(state_dict: Mapping[str, Any]) -> list[int] | None:
    """Hidden layer sizes of an rsl-rl MLP's state dict (``mlp.<i>.weight``, last one the output);
    None when it holds no such layers."""
    layers = sorted(
        (int(k.split(".")[1]), v)
        for k, v in state_dict.items()
        if re.fullmatch(r"mlp\.\d+\.weight", k) and getattr(v, "ndim", 0) == 2
    )
    if not layers:
        return None
    return [int(v.shape[0]) for _, v in layers[:-1]]


def shape_mismatches(stored: Mapping[str, Any], expected: Mapping[str, Any]) -> list[str]:
    """What differs between a stored state dict and a module's: ``"<key> (a, b) vs (c, d)"``,
    ``"<key> missing"``, ``"<key> unexpected"`` (empty when they fit)."""
    out = [f"{k} missing" for k in expected if k not in stored]
    out += [f"{k} unexpected" for k in stored if k not in expected]
    for k in expected:
        if k in stored:
            a, b = tuple(getattr(stored[k], "shape", ())), tuple(expected[k].shape)
            if a != b:
                out.append(f"{k} {a} stored vs {b} here")
    return out


def check_compatible(ckpt: dict, task_id: str, variant: str, path: str | Path = "<checkpoint>") -> None:
    """Raise if a checkpoint was trained on another task or controller variant."""
    infos = ckpt["infos"]
    if infos["variant"] != variant:
        raise CheckpointError(
            f"checkpoint {path} is for variant {infos['variant']!r} (task {infos['task_id']!r}), "
            f"cannot resume/play task {task_id!r} of variant {variant!r}: action spaces differ"
        )
    if base_task(infos["task_id"]) != base_task(task_id):
        raise CheckpointError(
            f"checkpoint {path} was trained on task {infos['task_id']!r}, not {task_id!r} "
            "(pass the matching task, or --task to override for play)"
        )


def base_task(task_id: str) -> str:
    """Task id without the ``-Play`` suffix (a Play twin shares its training task's checkpoints)."""
    return task_id[: -len("-Play")] if task_id.endswith("-Play") else task_id


def variant_of(task_id: str) -> str:
    """``T1-Kick-Hybrid(-Play)`` → ``Hybrid``: the last dash-separated part of the base id."""
    return base_task(task_id).rsplit("-", 1)[-1]


def sha256_file(path: str | Path) -> str:
    """Hex sha256 of a file (read in 1 MiB blocks): identifies a checkpoint across copies."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def is_policy_only(ckpt: dict) -> bool:
    """Whether a loaded checkpoint is a policy-only file (no optimiser state)."""
    return bool(ckpt["infos"].get("policy_only", False))


def policy_only(ckpt: dict, source_sha256: str | None = None) -> dict:
    """The policy-only copy of a full training checkpoint: actor / critic weights (normalisers
    included), iteration and metadata; no optimiser state. ``infos["learning_rate"]`` keeps the
    learning rate the optimiser had (its param group's ``lr``) for a resume."""
    if is_policy_only(ckpt):
        return ckpt
    groups = ckpt["optimizer_state_dict"].get("param_groups") or [{}]
    infos = dict(ckpt["infos"])
    infos.update(policy_only=True, source_sha256=source_sha256)
    if "lr" in groups[0]:
        infos["learning_rate"] = float(groups[0]["lr"])
    keep = {k: v for k, v in ckpt.items() if k not in ("optimizer_state_dict", "infos")}
    keep = {k: v for k, v in keep.items() if not k.startswith("rnd_optimizer")}
    return {**keep, "infos": infos}


def restore_env_state(env: Any, ckpt: dict, path: str | Path, log=print) -> bool:
    """Give ``env`` the training state the checkpoint kept (``env_state``: the adaptive sampler's
    failure counts) when both have it; a checkpoint of another clip or set (other bins) keeps
    none, said in one line. Returns whether it was restored. Older checkpoints have no
    ``env_state``: the sampler starts uniform, as it always did on a resume."""
    state = ckpt.get("env_state")
    if state is None or not hasattr(env, "load_state_dict"):
        return False
    try:
        env.load_state_dict(state)
    except (KeyError, ValueError) as e:
        log(f"[train] {path}: start-phase sampler state not restored ({e}): it starts uniform")
        return False
    return True
