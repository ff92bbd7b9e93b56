"""Checkpoint -> policy: the one path that play, sim2sim, export and the evaluations use.

:func:`load_policy` reads a training checkpoint (``weights_only=True``, validated by
:mod:`hybridmimic_rl.rl.checkpoint`), rebuilds its rsl-rl actor with the stored network config
and weights, and returns it as a :class:`Policy` (observation normaliser -> MLP -> the Gaussian's
mean: the deterministic action, the same module the ONNX export writes) together with the env
config to run it in: the task's ``-Play`` twin (or ``task``) with the fields that shape the
policy's inputs and outputs taken from the checkpoint (:data:`RESTORED_FIELDS`,
``observations.history``, ``command.motion``), so a run trained with overrides plays with them.
"""

from __future__ import annotations

import copy
import dataclasses
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict

from hybridmimic_rl.rl.checkpoint import CheckpointError, base_task, check_compatible, load_checkpoint

RESTORED_FIELDS = ("variant", "actions", "controller", "decimation", "physics_dt")

# Fields a checkpoint's env config may lack because it was written before they existed, with the
# value the run was trained with: runs before ``ActionsCfg.joint_pos_base`` (2026-12-25) commanded
# q_cmd from the default pose, which is no longer the field's default; runs before
# ``ActionsCfg.xdot_base`` commanded xdot_cmd from zero.
LEGACY_ENV_FIELDS: dict[tuple[str, ...], Any] = {
    ("actions", "joint_pos_base"): "default",
    ("actions", "xdot_base"): "zero",
}


def stored_env_cfg(infos: dict) -> dict:
    """A checkpoint's JSON env config (``infos["env_cfg"]``) with every field of
    :data:`LEGACY_ENV_FIELDS` it lacks set to the value it was trained with (a copy; the checkpoint
    is not changed)."""
    plain = copy.deepcopy(infos["env_cfg"])
    for path, value in LEGACY_ENV_FIELDS.items():
        node = plain
        for key in path[:-1]:
            node = node.setdefault(key, {})
        node.setdefault(path[-1], value)
    return plain


def restore_fields(cfg: Any, plain: dict, fields: tuple[str, ...]) -> None:
    """Copy ``fields`` of a checkpoint's JSON env config back into a dataclass config (recursively).
    A term's function stays the config's own: the JSON only records its name."""
    for name in fields:
        if name not in plain:
            continue
        cur = getattr(cfg, name)
        if dataclasses.is_dataclass(cur):
            restore_fields(cur, plain[name], tuple(f.name for f in dataclasses.fields(cur)))
        elif callable(cur):
            continue
        else:
            val = plain[name]
            setattr(cfg, name, tuple(val) if isinstance(cur, tuple) and isinstance(val, list) else val)


def policy_env_cfg(
    ckpt: dict,
    task: str | None = None,
    backend: str | None = None,
    device: str = "cpu",
    motion: str | None = None,
    num_envs: int = 1,
    path: str | Path = "<checkpoint>",
):
    """``(task id, env config)`` to run a checkpoint's policy in: ``<checkpoint task>-Play`` unless
    ``task`` (same variant and motion family required); backend warp on cuda, mjc otherwise;
    ``path`` names the checkpoint in errors."""
    import tasks

    infos = ckpt["infos"]
    task = task or base_task(infos["task_id"]) + "-Play"
    try:  # through the gymnasium registry (a user's task: its module imported first, play.py --import)
        env_cfg, _ = tasks.get_cfgs(task)
    except tasks.UnknownTaskError as e:
        ext = list(infos.get("ext_modules") or [])
        hint = (
            f"; the run registered it with ext={','.join(ext)}: pass --import {' --import '.join(ext)}"
            if ext else ""
        )
        raise CheckpointError(f"checkpoint task {infos['task_id']!r}: {e}{hint}") from None
    check_compatible(ckpt, task, env_cfg.variant, path)
    plain = stored_env_cfg(infos)
    restore_fields(env_cfg, plain, RESTORED_FIELDS)
    env_cfg.observations.history = int(
        plain.get("observations", {}).get("history", env_cfg.observations.history)
    )
    # the actor / critic terms as trained (an opt-in term's enabled flag, the noise widths)
    restore_fields(env_cfg.observations, plain.get("observations", {}), ("policy", "critic"))
    env_cfg.command.motion = motion or plain.get("command", {}).get("motion", env_cfg.command.motion)
    env_cfg.num_envs = num_envs
    env_cfg.device = device
    env_cfg.backend = backend or ("warp" if str(device).startswith("cuda") else "mjc")
    env_cfg.validate()
    return task, env_cfg


def build_actor(ckpt: dict, device: str = "cpu") -> torch.nn.Module:
    """The rsl-rl actor (``MLPModel``) of a checkpoint, rebuilt from its stored config and weights."""
    from rsl_rl.utils import resolve_class

    cfg = ckpt["infos"]["agent_cfg"]
    sd = ckpt["actor_state_dict"]
    obs = TensorDict({"actor_obs": torch.zeros(1, actor_obs_dim(ckpt))}, batch_size=[1])
    actor_class, actor_cfg = resolve_class(cfg["actor"])
    actor = actor_class(obs, {"actor": ["actor_obs"]}, "actor", actor_num_actions(ckpt), **actor_cfg)
    actor.load_state_dict(sd, strict=True)
    return actor.to(device).eval()


def actor_num_actions(ckpt: dict) -> int:
    """Size of the actor's output (the action)."""
    sd = ckpt["actor_state_dict"]
    for key in ("distribution.std_param", "distribution.log_std_param"):
        if key in sd:
            return int(sd[key].shape[0])
    last = max(
        (k for k in sd if k.startswith("mlp.") and k.endswith(".weight")), key=lambda k: int(k.split(".")[1])
    )
    return int(sd[last].shape[0])


def actor_obs_dim(ckpt: dict) -> int:
    """Size of the actor's input (the actor observation groups concatenated)."""
    return int(ckpt["actor_state_dict"]["mlp.0.weight"].shape[1])


class DeterministicActor(torch.nn.Module):
    """normaliser -> MLP -> deterministic output (the mean of the Gaussian); what ONNX exports."""

    def __init__(self, actor: torch.nn.Module) -> None:
        super().__init__()
        m = actor.as_onnx(verbose=False)
        self.obs_normalizer, self.mlp, self.out = m.obs_normalizer, m.mlp, m.deterministic_output

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.out(self.mlp(self.obs_normalizer(obs)))


@dataclasses.dataclass
class Policy:
    """A checkpoint's deterministic policy: ``policy(obs TensorDict) -> actions (N, num_actions)``
    (the actor's observation groups concatenated in ``obs_groups["actor"]`` order)."""

    actor: DeterministicActor
    obs_groups: tuple[str, ...]
    checkpoint: dict
    task: str  # the task id of the env config load_policy returned with it
    path: Path | None = None

    def __call__(self, obs: TensorDict) -> torch.Tensor:
        with torch.no_grad():
            return self.actor(torch.cat([obs[g] for g in self.obs_groups], dim=-1))

    @property
    def obs_dim(self) -> int:
        return actor_obs_dim(self.checkpoint)

    @property
    def num_actions(self) -> int:
        return actor_num_actions(self.checkpoint)


def load_policy(
    ckpt: str | Path | dict,
    *,
    task: str | None = None,
    backend: str | None = None,
    device: str = "cpu",
    motion: str | None = None,
    num_envs: int = 1,
) -> tuple[Policy, Any]:
    """``(policy, env_cfg)`` of a checkpoint file (or an already loaded checkpoint dict): the
    policy on ``device`` and the config of the env to run it in (see :func:`policy_env_cfg`).
    Raises :class:`~hybridmimic_rl.rl.checkpoint.CheckpointError` naming the file."""
    path = None if isinstance(ckpt, dict) else Path(ckpt)
    ck = ckpt if isinstance(ckpt, dict) else load_checkpoint(path)
    task, env_cfg = policy_env_cfg(ck, task, backend, device, motion, num_envs, path or "<checkpoint>")
    groups = tuple(ck["infos"]["agent_cfg"]["obs_groups"]["actor"])
    actor = DeterministicActor(build_actor(ck, device=str(device))).eval()
    return Policy(actor, groups, ck, task, path), env_cfg
