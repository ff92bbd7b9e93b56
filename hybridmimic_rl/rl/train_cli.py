"""``python train.py task=T1-Kick-Hybrid key=value ...``: option parsing and the training run.

Keys (top level): ``task num_envs device backend max_iterations seed run_name logger resume
save_interval experiment_name log_root distributed dist_backend print_block``, ``ext`` (alias
``import``: a module that registers tasks of its own, a dotted name or a ``.py`` path, imported
before the task is looked up in the gymnasium registry); ``env.<field>``
sets a field of the task's env config (``MimicEnvCfg``), any other dotted key a field of the
agent (runner/PPO) config, e.g. ``algorithm.learning_rate=3e-4``, ``actor.hidden_dims=[256,128]``
or ``num_steps_per_env=32``.  Types come from the config dataclasses.

Defaults: with CUDA, ``device=cuda backend=warp`` and the task's own sizes (``T1-Kick-Hybrid``
unless given); without CUDA a CPU profile (:data:`CPU_PROFILE`: mjc backend, 64 envs, a
[256,128,128] network, one minibatch, initial action std 0.3, 100 iterations), and when no task is
given the embedded default ``T1-ArmWave-BeyondMimic`` with :data:`CPU_DEMO` (joint action scale
x 10, no entropy bonus, 250 iterations), the CPU run that visibly learns. Each profile entry is
only applied where the user did not set that key.
"""

from __future__ import annotations

import os
import time
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from hybridmimic_rl.rl.checkpoint import CheckpointError
from hybridmimic_rl.rl.config import runner_dict
from hybridmimic_rl.rl.console import OBS_SETS_BLOCK, filtered_stdout
from hybridmimic_rl.rl.overrides import OverrideError, parse_kv_args, parse_value, set_by_path, to_plain
from hybridmimic_rl.rl.preflight import (
    InputError,
    check_clip,
    check_device,
    check_resume,
    check_run_lengths,
    clip_label,
    fail,
)
from robots.t1 import constants as C

DEFAULT_GPU_TASK = "T1-Kick-Hybrid"
DEFAULT_CPU_TASK = "T1-ArmWave-BeyondMimic"
# Applied on CPU-only machines to keys the user did not set (the task config's sizes are GPU sizes).
# At 1536 samples per iteration the paper's motions do not learn measurably on a CPU (docs/USAGE.md,
# "How much it learns on a CPU": the policy gradient of one iteration is noise), so these are
# pipeline-check sizes; CPU_DEMO below makes the default task one that does learn visibly.
CPU_PROFILE: dict[str, str] = {
    "env.backend": "mjc",
    "env.device": "cpu",
    "env.num_envs": "64",
    "actor.hidden_dims": "[256,128,128]",
    "critic.hidden_dims": "[256,128,128]",
    # One minibatch of 64 x 24 = 1536 samples: with 4 minibatches of 384 the noisy small-batch steps
    # drive the adaptive learning rate to its 1e-5 floor (docs/USAGE.md, "Training").
    "algorithm.num_mini_batches": "1",
    # Exploration noise std 0.3 instead of 1: at std 1 over 54 action dimensions the action-rate and
    # torque-limit penalties of the noise outweigh the tracking terms (the step reward is negative).
    "actor.distribution_cfg.init_std": "0.3",
    "max_iterations": "100",
}
# Also applied (to keys the user did not set) when no task is given on a CPU-only machine, i.e. for
# the embedded default task: the arm-wave clip (a standing robot, stable open loop) with the joint
# action scale x 10 (0.14-0.6 rad per unit instead of BeyondMimic's 0.014-0.06 for the T1, so that
# std-0.3 exploration moves the arms visibly) and no entropy bonus (without a usable gradient it
# only widens the noise). Its learning, measured against a frozen policy, is in docs/USAGE.md.
CPU_DEMO: dict[str, str] = {
    "env.actions.joint_pos_scale": "[" + ",".join(f"{10 * s:.6g}" for s in C.ACTION_SCALE_BEYONDMIMIC) + "]",
    "algorithm.entropy_coef": "0.0",
    "max_iterations": "250",  # 384 k env steps
}
_SHORTCUTS = {"num_envs": "env.num_envs", "backend": "env.backend", "seed": "env.seed"}
_IMPORT_KEYS = ("ext", "import")  # ext=my_pkg.tasks (or a .py path; comma-separated for several)


@dataclass
class TrainOptions:
    task: str = ""
    device: str = ""  # "" → cuda if available else cpu
    max_iterations: int | None = None  # None → the agent config's
    save_interval: int | None = None
    run_name: str = ""
    experiment_name: str | None = None
    logger: str = "tensorboard"
    resume: str | None = None
    log_root: str = "logs"
    distributed: bool = False
    dist_backend: str | None = None  # None → nccl on cuda, gloo on cpu
    print_block: bool = False  # print rsl-rl's full per-iteration block (and its start-up prints) as well
    seed: int | None = None
    init_at_random_ep_len: bool = False


@dataclass
class TrainSetup:
    opts: TrainOptions
    env_cfg: Any
    agent_cfg: Any
    applied: dict[str, Any] = field(default_factory=dict)  # key -> parsed value (what was overridden)
    ext_modules: list[str] = field(default_factory=list)  # ext= modules (a .py path made absolute)


def build_setup(argv: list[str], cuda: bool | None = None) -> TrainSetup:
    """Parse ``key=value`` args, load the task's configs and apply every override (clear errors)."""
    import tasks
    from tasks.ext import split_modules

    cuda = torch.cuda.is_available() if cuda is None else cuda
    kv = parse_kv_args(argv)
    ext_modules: list[str] = []
    for key in _IMPORT_KEYS:  # a user's module that registers its own tasks, imported first
        if key in kv:
            names = split_modules(kv.pop(key))
            tasks.import_modules(names)
            ext_modules += [str(Path(n).expanduser().resolve()) if n.endswith(".py") else n for n in names]
    opts = TrainOptions()
    hints = typing.get_type_hints(TrainOptions)
    env_kv: dict[str, str] = {}
    agent_kv: dict[str, str] = {}
    for key, text in kv.items():
        key = _SHORTCUTS.get(key, key)
        if key.startswith("env."):
            env_kv[key[4:]] = text
        elif key.startswith("agent."):
            agent_kv[key[6:]] = text
        elif key in hints:
            setattr(opts, key, parse_value(text, hints[key], key))
        else:
            agent_kv[key] = text  # a runner field (num_steps_per_env) or section.field
    demo = not opts.task and not cuda
    if not opts.task:
        opts.task = DEFAULT_GPU_TASK if cuda else DEFAULT_CPU_TASK
    try:  # through the gymnasium registry: the spec's env_cfg / rsl_rl_cfg entry points
        env_cfg, agent_cfg = tasks.get_cfgs(opts.task)
    except tasks.UnknownTaskError as e:
        raise OverrideError(str(e)) from None
    task_motion = env_cfg.command.motion  # the task's own clip (run naming below)
    if not opts.device:
        opts.device = "cuda" if cuda else "cpu"
    profile = (
        {**CPU_PROFILE, **(CPU_DEMO if demo else {})}
        if not opts.device.startswith("cuda")
        else {"env.backend": "warp", "env.device": opts.device}
    )
    applied: dict[str, Any] = {}
    for key, text in profile.items():
        sect, _, sub = key.partition(".")
        if (sect == "env" and sub in env_kv) or (sect != "env" and key in agent_kv):
            continue
        if key == "max_iterations" and opts.max_iterations is not None:
            continue
        tgt = env_cfg if sect == "env" else agent_cfg
        applied[key] = set_by_path(tgt, sub if sect == "env" else key, text, key)
    for sub, text in env_kv.items():
        applied["env." + sub] = set_by_path(env_cfg, sub, text, "env." + sub)
    for sub, text in agent_kv.items():
        applied[sub] = set_by_path(agent_cfg, sub, text, sub)
    if opts.seed is not None:
        env_cfg.seed = opts.seed
    for name, value in (
        ("max_iterations", opts.max_iterations),
        ("save_interval", opts.save_interval),
        ("run_name", opts.run_name or None),
        ("logger", opts.logger),
        ("experiment_name", opts.experiment_name),
    ):
        if value is not None:
            _set_agent(agent_cfg, name, value)
    if opts.experiment_name is None:  # named after the clip actually used
        exp = _get(agent_cfg, "experiment_name") or opts.task
        _set_agent(agent_cfg, "experiment_name", experiment_name(exp, task_motion, env_cfg.command.motion))
    try:
        check_run_lengths(agent_cfg)
    except InputError as e:
        raise OverrideError(str(e)) from None
    if hasattr(env_cfg, "validate"):
        env_cfg.validate()
    return TrainSetup(opts, env_cfg, agent_cfg, applied, ext_modules)


def experiment_name(base: str, task_motion: str, motion: str) -> str:
    """The run's experiment (its folder under ``log_root``): ``base`` (the task's, i.e. the task id)
    or ``<base>+<clip>`` when ``env.command.motion`` is another clip than the task's own
    (:func:`~hybridmimic_rl.rl.preflight.clip_label`: a library name, or a file's stem)."""
    label, own = clip_label(str(motion)), clip_label(str(task_motion))
    return base if label == own else f"{base}+{label}"


def _set_agent(agent_cfg: Any, name: str, value: Any) -> None:
    if isinstance(agent_cfg, dict):
        agent_cfg[name] = value
    else:
        setattr(agent_cfg, name, value)


def _get(cfg: Any, name: str, default: Any = None) -> Any:
    return cfg.get(name, default) if isinstance(cfg, dict) else getattr(cfg, name, default)


def make_log_dir(setup: TrainSetup) -> Path:
    exp = _get(setup.agent_cfg, "experiment_name", "hybridmimic") or "hybridmimic"
    stamp = time.strftime("%Y-%m-%d_%H-%M-%S")
    name = stamp + (f"_{setup.opts.run_name}" if setup.opts.run_name else "")
    return Path(setup.opts.log_root) / exp / name


def run_training(setup: TrainSetup, log_dir: str | Path | None = None):
    """Build env + runner, optionally resume, train; returns the runner (its ``history``/``last_saved``)."""
    from hybridmimic_rl.rl.distributed import dist_info_from_env, rank_device
    from hybridmimic_rl.rl.runner import HybridRunner

    opts = setup.opts
    info = dist_info_from_env()
    if info.enabled and not opts.distributed:
        raise InputError(f"WORLD_SIZE={info.world_size} is set: pass distributed=true for data-parallel")
    check_device(opts.device)  # bad inputs fail here, before an env, a runner or a run folder exists
    if _get(setup.env_cfg, "device") is not None:
        check_device(str(_get(setup.env_cfg, "device")), "env.device")
    check_clip(str(setup.env_cfg.command.motion))
    if opts.distributed and not info.enabled:
        print("[train] distributed=true but WORLD_SIZE<=1: training in a single process")
    device = rank_device(opts.device, info)
    env_cfg = setup.env_cfg
    if info.enabled:  # each rank its own envs (seeded apart) on its own device
        env_cfg.seed = int(env_cfg.seed) + info.rank
        if hasattr(env_cfg, "device"):
            env_cfg.device = device if str(env_cfg.device).startswith("cuda") else env_cfg.device
    torch.manual_seed(int(_get(env_cfg, "seed", 0)))
    variant = _get(env_cfg, "variant")
    train_cfg = runner_dict(setup.agent_cfg)
    env_plain = to_plain(env_cfg)
    if opts.resume:  # fail on an incompatible checkpoint before building the env
        check_resume(opts.resume, opts.task, variant, train_cfg, env_plain)
    if log_dir is None and info.is_main:
        log_dir = make_log_dir(setup)
    if not info.is_main:
        log_dir = None
    folders = (log_dir, Path(opts.resume).parent if opts.resume else None)  # this run's, the resumed run's
    for folder in sorted({Path(f).resolve() for f in folders if f}):
        _clean_partial_checkpoints(folder)
    env = make_env(env_cfg)
    with filtered_stdout(OBS_SETS_BLOCK, not opts.print_block):  # rsl-rl's "Resolved observation sets"
        runner = HybridRunner(
            env,
            train_cfg,
            str(log_dir) if log_dir else None,
            device,
            task_id=opts.task,
            variant=variant,
            env_cfg=env_plain,
            dist_backend=opts.dist_backend,
            print_block=opts.print_block,
            ext_modules=setup.ext_modules,
        )
    if opts.resume:
        runner.load(opts.resume)
        fresh = " (policy-only file: fresh optimiser, Adam moments start at zero)"
        print(
            f"[train] resumed {opts.resume} at iteration {runner.current_learning_iteration}, "
            f"lr {runner.alg.learning_rate:.3e}" + (fresh if runner.resumed_policy_only else "")
        )
    if info.is_main:
        print(
            f"[train] task {opts.task} ({variant}) | {env.num_envs} envs x {info.world_size} rank(s) on "
            f"{device} | backend {_get(env_cfg, 'backend')} | log dir {log_dir}"
        )
        if setup.applied:
            print("[train] overrides: " + ", ".join(f"{k}={v}" for k, v in setup.applied.items()))
    n_it = int(train_cfg.get("max_iterations", 1))
    if opts.max_iterations is not None:
        n_it = opts.max_iterations
    status = runner.learn(n_it, init_at_random_ep_len=opts.init_at_random_ep_len)
    runner.status = status
    if hasattr(env, "close"):
        env.close()
    return runner


def _clean_partial_checkpoints(folder: Path) -> None:
    """Remove the ``model_<N>.pt.tmp`` files a killed run left in ``folder`` (a checkpoint write
    is a ``.tmp`` file moved onto ``model_<N>.pt`` when complete: a ``.tmp`` is never a
    checkpoint), saying so."""
    from hybridmimic_rl.rl.checkpoint import remove_partial_checkpoints

    for path in remove_partial_checkpoints(folder):
        print(f"[train] removed {path}: a partial checkpoint write of a run killed while saving")


def make_env(env_cfg: Any):
    """``MimicEnv(cfg)`` for an already-overridden config (``tasks.make`` builds from a task id)."""
    from hybridmimic_rl.envs import MimicEnv

    return MimicEnv(env_cfg)


def main(argv: list[str]) -> int:
    """``train.py``: a bad option, clip, checkpoint or device is one line on stderr, exit code 2,
    and leaves nothing behind (it fails before the run folder is made)."""
    try:
        setup = build_setup(argv)
    except (OverrideError, ValueError) as e:
        return fail("train.py", e)
    try:
        runner = run_training(setup)
    except (InputError, CheckpointError) as e:
        return fail("train.py", e)
    if dist_rank0():
        print(f"[train] {runner.status}: last checkpoint {runner.last_saved}")
    from hybridmimic_rl.rl.distributed import shutdown_distributed

    shutdown_distributed()
    return 0


def dist_rank0() -> bool:
    return int(os.getenv("RANK", "0")) == 0
