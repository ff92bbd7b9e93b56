"""Tracking evaluation of a trained checkpoint in its own task: success rate, errors, time to a fall.

``python -m hybridmimic_rl.eval.track --checkpoint CKPT [--episodes 64] [--device cpu|cuda]
[--backend mjc|warp] [--gpu CARD] [--env key=value ...] [--out docs/results/<task>.json]
[--import MODULE]``

Every input is checked before an env is built (:func:`plan_track`; the ``--out`` path too): a
bad one is one line ``track: error: ...`` on stderr, exit code 2, nothing written.

The checkpoint's training task (its env config as trained: actions, controller, observation
history, clip, termination thresholds) with the early terminations ON and every randomisation
OFF: no events (startup / reset / push / controller-input noise), no observation noise, no
adaptive start sampling. The policy is the deterministic mean action. Two sets of ``--episodes``
episodes, each batched in one env of ``--episodes`` envs:

* **spread**: start phases ``t0_i = i * duration / episodes`` (i = 0 .. episodes-1), evenly over
  the clip, as training samples them;
* **from start**: every episode from phase 0.

An episode runs from its reference state at ``t0`` until the clip's end (``duration - t0``; the
env's time-out rule: the next phase would pass the last frame) or an early termination (anchor
height / orientation, end-effector height, physics failure). The env's own episode limit
(``terminations.max_episode_s``) is moved past the clip's end so that it never ends an episode
first, and since MimicEnv resets a done env at once, only each env's *first* episode counts.
Start phases are set by standing in for the env's start sampler (:class:`~.per_clip.SpreadStarts`) and
forcing one reset of all envs (a step with the episode counters at their limit); the env then
steps eagerly (no captured CUDA graph, which would keep the original sampler).

A checkpoint trained on a motion set runs ``--episodes`` episodes per clip of the set, all in one
env (each env tracks one clip), and adds a ``per_clip`` table (:mod:`hybridmimic_rl.eval.per_clip`).

Reported per set: success rate (episodes that reach the clip's end with no early termination),
mean body position error over the tracked bodies (m; the body-position reward's error: robot
bodies against the reference re-anchored to the robot's anchor), anchor position error (m, world)
and anchor orientation error (rad), all three averaged over every policy step of every episode
except its last (a done env is already reset when the step returns), and the mean time before a
fall (s, over the episodes that fell; null if none fell). ``iterations / env_steps /
train_wall_s`` come from the checkpoint (``iter``, ``tot_timesteps``, ``tot_time``); ``gpu`` from
``--gpu``, else the ``card`` of a chunk.json or run.json beside the checkpoint
(:mod:`hybridmimic_rl.rl.chunks`), else null. Per set and per episode also the anchor's travel
along the reference's and its final horizontal error (:mod:`.travel`: a policy that stays in
place but keeps its posture reaches the clip's end); the report's ``travel_ratio_from_start`` and
``final_xy_err_m_from_start`` are the from-phase-0 set's. Per set also the joints against the
reference's (:mod:`.joints`: RMS error, and each hinge's range of motion as a fraction of the
reference's); ``leg_amplitude_ratio_from_start`` and ``joint_rms_err_rad_from_start`` are the
from-phase-0 set's.
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import math
import sys
from pathlib import Path
from typing import Any

import torch

from hybridmimic_rl.eval.joints import JointLog
from hybridmimic_rl.eval.per_clip import (
    SpreadStarts,
    clips_note,
    print_track_table,
    spread_starts,
    track_report,
)
from hybridmimic_rl.eval.preflight import EvalParser, check_count, check_out_file, check_policy_checkpoint
from hybridmimic_rl.eval.travel import TravelLog, headline
from hybridmimic_rl.eval.travel import summary as travel_summary
from hybridmimic_rl.rl.preflight import InputError, check_device

REPORT_FORMAT = "hybridmimic-track-1"
REQUIRED_FIELDS = (
    "task",
    "gpu",
    "iterations",
    "env_steps",
    "train_wall_s",
    "success_rate",
    "success_rate_from_start",
    "body_pos_err_m",
    "anchor_pos_err_m",
    "anchor_ori_err_rad",
)
# MimicEnvCfg fields that describe the machine of the training run, not the policy's task
MACHINE_FIELDS = ("num_envs", "backend", "device", "backend_cfg", "cuda_graph", "seed")
CLIP_END_MARGIN_S = 1.0  # max_episode_s = clip duration + this: the clip's end always comes first


class TrackError(InputError):
    """Bad input (checkpoint, option, override); the message names it."""


def spread_phases(duration: float, n: int) -> list[float]:
    """``n`` start phases evenly over ``[0, duration)``."""
    return [i * duration / n for i in range(n)]


def set_eval_conditions(env_cfg, episodes: int, device: str, backend: str) -> None:
    """An env config for evaluation, in place: ``episodes`` envs on ``device`` / ``backend``, eager,
    randomisation, observation noise and adaptive / fixed start sampling off, terminations on."""
    env_cfg.num_envs, env_cfg.device, env_cfg.backend = episodes, device, backend
    env_cfg.cuda_graph = False
    env_cfg.events.enabled = False
    env_cfg.observations.noise = False
    env_cfg.command.adaptive = False
    env_cfg.command.fixed_start_phase = None
    env_cfg.terminations.enabled = True


def eval_env_cfg(ckpt: dict, episodes: int, device: str, backend: str, overrides: list[str]):
    """The checkpoint's task config as trained, terminations on, randomisation off, ``overrides``
    (``key=value`` on MimicEnvCfg fields, e.g. ``terminations.anchor_height.params.threshold=0.1``)
    on top."""
    import tasks
    from hybridmimic_rl.rl.checkpoint import base_task
    from hybridmimic_rl.rl.overrides import OverrideError, parse_kv_args, set_by_path
    from hybridmimic_rl.rl.policy import restore_fields, stored_env_cfg

    infos = ckpt["infos"]
    try:
        env_cfg, _ = tasks.get_cfgs(base_task(infos["task_id"]))
    except KeyError as e:
        raise TrackError(f"checkpoint task {infos['task_id']!r} is not a known task: {e}") from e
    fields = tuple(f.name for f in dataclasses.fields(env_cfg) if f.name not in MACHINE_FIELDS)
    restore_fields(env_cfg, stored_env_cfg(infos), fields)
    set_eval_conditions(env_cfg, episodes, device, backend)
    try:
        for key, text in parse_kv_args(overrides).items():
            set_by_path(env_cfg, key, text, f"--env {key}")
        env_cfg.validate()
    except (OverrideError, ValueError) as e:
        raise TrackError(str(e)) from e
    return env_cfg


def step_errors(env) -> torch.Tensor:
    """``(3, N)``: mean tracked-body position error (m), anchor position error (m), anchor
    orientation error (rad) of the current state against the reference."""
    from hybridmimic_rl.math.quat import quat_error_magnitude

    ids, s, ref = env.tracked_ids, env.sim, env.ref
    body = torch.linalg.norm(env.ref_body_pos_rel[:, ids] - s.body_pos_w[:, ids], dim=-1).mean(-1)
    anchor = torch.linalg.norm(ref.body_pos_w[:, 0] - s.body_pos_w[:, 0], dim=-1)
    ori = quat_error_magnitude(ref.body_quat_w[:, 0], s.body_quat_w[:, 0])
    return torch.stack([body, anchor, ori])


def rollout(env, act, phases: list[float], label: str, log=print, clips: list[int] | None = None) -> dict:
    """Each env's first episode from its start phase (on its clip of a motion set, ``clips``; see
    the module docstring); the set's summary."""
    N, dev, dt = env.num_envs, env.device, env.dt
    env.sampler.phases = torch.tensor(phases, dtype=torch.float32, device=dev)
    env.sampler.clips = None if clips is None else torch.tensor(clips, dtype=torch.long, device=dev)
    env.episode_length_buf = torch.full((N,), int(env.max_episode_length), dtype=torch.long, device=dev)
    obs, _, dones, _ = env.step(torch.zeros(N, env.num_actions, device=dev))  # forces a reset of all
    if not bool(dones.all()) or not torch.allclose(env.phase_s, env.sampler.phases):
        raise RuntimeError("track: the forcing step did not reset every env to its start phase")
    travel, joints = TravelLog(env), JointLog(env.sim.qpos.shape[1] - 7, dev)
    alive = torch.ones(N, dtype=torch.bool, device=dev)
    fell = torch.zeros(N, dtype=torch.bool, device=dev)
    length = torch.zeros(N, dtype=torch.long, device=dev)
    sums = torch.zeros(3, N, dtype=torch.float64, device=dev)
    samples = torch.zeros(N, dtype=torch.long, device=dev)
    k_max = int(math.ceil((max(env.motion.durations_s) - min(phases)) / dt)) + 2
    every = max(1, k_max // 10)
    for k in range(k_max):
        with torch.inference_mode():
            a = act(obs)
        obs, _, dones, extras = env.step(a)
        dones = dones.bool()
        ended = alive & dones
        fell |= ended & ~extras["time_outs"].bool()
        length[ended] = k + 1
        live = alive & ~dones
        sums += step_errors(env).double() * live
        travel.record(env, live)
        joints.record(env.sim.qpos[:, 7:], env.ref.joint_pos, live)
        samples += live
        alive &= ~dones
        running = int(alive.sum())
        if (k + 1) % every == 0 or running == 0:
            log(f"[track] {label}: step {k + 1}/{k_max} | running {running}/{N} | fell {int(fell.sum())}")
        if running == 0:
            break
    else:
        raise RuntimeError(f"track: {int(alive.sum())} episodes still running after {k_max} steps")
    n = int(samples.sum())
    err = (sums.sum(1) / n).tolist() if n else [None, None, None]
    fall_s = (length[fell].double() * dt).tolist()
    ratios, final_err = travel.per_episode()
    return {
        "episodes": N,
        "success_rate": float((~fell).double().mean()),
        "falls": int(fell.sum()),
        "body_pos_err_m": err[0],
        "anchor_pos_err_m": err[1],
        "anchor_ori_err_rad": err[2],
        "mean_time_to_fall_s": sum(fall_s) / len(fall_s) if fall_s else None,
        "mean_episode_s": float(length.double().mean() * dt),
        "error_samples": n,
        **travel_summary(ratios, final_err),
        **joints.summary(),
        "per_episode": {
            "start_phase_s": phases,
            "length_s": (length.double() * dt).tolist(),
            "fell": fell.tolist(),
            "error_sums": sums.T.tolist(),  # per episode: the three errors summed over its steps
            "error_samples": samples.tolist(),
            "travel_ratio": ratios,
            "final_xy_err_m": final_err,
        },
    }


def card_beside(ckpt_path: Path) -> str | None:
    """The card a checkpoint was trained on, from a chunk.json (a chunk folder) or a run.json (a run
    folder of :mod:`hybridmimic_rl.rl.chunks`: the cards of the chunks up to the one that wrote
    this checkpoint) in its folder; None when neither names one."""
    folder = ckpt_path.parent
    if (folder / "chunk.json").is_file():
        return json.loads((folder / "chunk.json").read_text()).get("card") or None
    if not (folder / "run.json").is_file():
        return None
    chunks = json.loads((folder / "run.json").read_text()).get("chunks", [])
    from hybridmimic_rl.rl.checkpoint import sha256_file

    sha = sha256_file(ckpt_path)
    upto = next((i for i, c in enumerate(chunks) if c.get("sha256") == sha), None)
    if upto is None:
        return None
    cards = list(dict.fromkeys(c["card"] for c in chunks[: upto + 1] if c.get("card")))
    return ", ".join(cards) or None


@dataclasses.dataclass
class TrackPlan:
    """One checked tracking evaluation (:func:`plan_track`): nothing of it is built or written yet."""

    ckpt_path: Path
    ckpt: dict
    env_cfg: Any
    clips: Any  # the checkpoint's clip or motion set (motion.motion_set.ClipSet, one clip: a 1-set)
    episodes: int
    device: str
    backend: str
    gpu: str | None
    env_overrides: list[str]


def plan_track(
    ckpt_path: str | Path,
    episodes: int = 64,
    device: str | None = None,
    backend: str | None = None,
    gpu: str | None = None,
    env_overrides: list[str] | None = None,
) -> TrackPlan:
    """Check every input before an env is built (:class:`TrackError` names the first problem): the
    episode count, the device and backend, the checkpoint (loads, its sizes fit its variant, its
    task is known), the ``--env`` overrides on its task config, and its clip or every clip of its
    motion set (loads, longer than one policy step)."""
    from hybridmimic_rl.motion.motion_set import load_motion_set

    ckpt_path = Path(ckpt_path)
    try:
        check_count(episodes, "--episodes")
        device = device or ("cuda" if torch.cuda.is_available() else "cpu")
        check_device(device, "--device")
        if backend is not None and backend not in ("mjc", "warp"):
            raise TrackError(f"--backend must be 'mjc' or 'warp', got {backend!r}")
        backend = backend or ("warp" if device.startswith("cuda") else "mjc")
        ckpt, _ = check_policy_checkpoint(ckpt_path)
    except InputError as e:
        raise TrackError(str(e)) from None
    overrides = list(env_overrides or [])
    cfg = eval_env_cfg(ckpt, episodes, device, backend, overrides)
    try:
        clips = load_motion_set(cfg.command.motion)  # a motion set: every clip, `episodes` each
    except (OSError, ValueError, KeyError) as e:
        raise TrackError(f"motion clip {cfg.command.motion!r} of {ckpt_path} cannot be loaded: {e}") from e
    dt = float(cfg.physics_dt) * int(cfg.decimation)
    for name, clip in zip(clips.names, clips.clips, strict=True):  # a set: each of its clips
        if float(clip.duration) < dt:
            what = repr(cfg.command.motion) if len(clips) == 1 else f"{name!r} of {cfg.command.motion!r}"
            raise TrackError(f"clip {what} ({clip.duration:.3f} s) is shorter than a policy step")
    return TrackPlan(ckpt_path, ckpt, cfg, clips, episodes, device, backend, gpu, overrides)


def run_track(plan: TrackPlan, log=print) -> dict:
    """Both sets of rollouts of a checked plan (``episodes`` per clip of a motion set, in one env);
    the JSON-able report (:data:`REQUIRED_FIELDS` and more; a set adds ``per_clip`` rows)."""
    from hybridmimic_rl.envs.mimic_env import MimicEnv
    from hybridmimic_rl.rl.policy import load_policy

    ckpt, cfg, clips, episodes = plan.ckpt, plan.env_cfg, plan.clips, plan.episodes
    infos = ckpt["infos"]
    duration = max(float(c.duration) for c in clips.clips)
    ids, phases = spread_starts(clips, episodes, spread_phases)
    cfg.num_envs = len(ids)
    cfg.terminations.max_episode_s = duration + CLIP_END_MARGIN_S
    env = MimicEnv(cfg, clip=clips)
    try:
        act, _ = load_policy(ckpt, device=str(env.device))  # the deterministic (mean) action

        env.sampler = SpreadStarts(torch.zeros(len(ids), device=env.device))
        log(
            f"[track] {infos['task_id']} iteration {ckpt['iter']}: {episodes} episodes per set, clip "
            f"{duration:.2f} s, {plan.backend} on {plan.device}" + clips_note(clips)
        )
        spread = rollout(env, act, phases, "spread starts", log, ids)
        start = rollout(env, act, [0.0] * len(ids), "from phase 0", log, ids)
        failures = env.physics_failures
    finally:
        env.close()
    tc = cfg.terminations
    return {
        "format": REPORT_FORMAT,
        "task": infos["task_id"],
        "gpu": plan.gpu or card_beside(plan.ckpt_path),
        "iterations": int(ckpt["iter"]),
        "env_steps": int(infos.get("tot_timesteps", 0)),
        "train_wall_s": float(infos.get("tot_time", 0.0)),
        "success_rate": spread["success_rate"],
        "success_rate_from_start": start["success_rate"],
        "body_pos_err_m": spread["body_pos_err_m"],
        "anchor_pos_err_m": spread["anchor_pos_err_m"],
        "anchor_ori_err_rad": spread["anchor_ori_err_rad"],
        "mean_time_to_fall_s": spread["mean_time_to_fall_s"],
        "travel_ratio_from_start": start["travel_ratio"],
        "final_xy_err_m_from_start": start["final_xy_err_m"],
        "leg_amplitude_ratio_from_start": start["leg_amplitude_ratio"],
        "joint_rms_err_rad_from_start": start["joint_rms_err_rad"],
        "episodes": episodes,
        "device": plan.device,
        "backend": plan.backend,
        "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "checkpoint": str(plan.ckpt_path),
        "motion": cfg.command.motion,
        "clip_duration_s": duration,
        "policy_dt": env.dt,
        "terminations": {
            "anchor_height_m": tc.anchor_height.params["threshold"],
            "anchor_ori_gz": tc.anchor_ori.params["threshold"],
            "ee_height_m": tc.ee_height.params["threshold"],
        },
        "env_overrides": plan.env_overrides,
        "physics_failures": failures,
        "spread": spread,
        "from_start": start,
        **track_report(clips, ids, spread, start, env.dt),  # a set: "per_clip" rows
    }


def evaluate(
    ckpt_path: str | Path,
    episodes: int = 64,
    device: str | None = None,
    backend: str | None = None,
    gpu: str | None = None,
    env_overrides: list[str] | None = None,
    log=print,
) -> dict:
    """:func:`plan_track` then :func:`run_track`: the report of both sets of rollouts."""
    return run_track(plan_track(ckpt_path, episodes, device, backend, gpu, env_overrides), log)


def write_report(path: str | Path, report: dict) -> Path:
    from hybridmimic_rl.eval.report import atomic_write_json

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_json(path, report)
    return path


def main(argv: list[str] | None = None) -> int:
    """Parse, check every input (one line on stderr, exit code 2), then run and write the report."""
    p = EvalParser(prog="python -m hybridmimic_rl.eval.track", error_prog="track",
                   description=__doc__.split("\n")[0])  # fmt: skip
    p.add_argument("--checkpoint", required=True)
    p.add_argument("--episodes", type=int, default=64, help="episodes per set = envs of the batch")
    p.add_argument("--device", default=None, help="default: cuda if available, else cpu")
    p.add_argument("--backend", default=None, choices=["mjc", "warp"], help="default: warp on cuda, else mjc")
    p.add_argument("--gpu", default=None, help="the card it was trained on (default: chunk.json/run.json's)")
    p.add_argument("--env", action="append", default=[], metavar="KEY=VALUE",
                   help="MimicEnvCfg field override (repeatable), e.g. "
                        "terminations.anchor_height.params.threshold=0.1")  # fmt: skip
    p.add_argument("--out", default=None, help="JSON report (default: <checkpoint dir>/track_<task>.json)")
    p.add_argument("--import", dest="imports", action="append", default=[], metavar="MODULE",
                   help="import a module that registers its own tasks first (repeatable)")  # fmt: skip
    a = p.parse_args(argv)
    from hybridmimic_rl.rl.preflight import fail

    try:
        import tasks  # a bad $HYBRIDMIMIC_CLIPS folder or --import module: one line

        tasks.import_modules(a.imports)
    except ValueError as e:  # TaskRegistrationError
        return fail("track", e)
    try:
        plan = plan_track(a.checkpoint, a.episodes, a.device, a.backend, a.gpu, a.env)
        task = plan.ckpt["infos"]["task_id"]
        out = check_out_file(a.out or Path(a.checkpoint).parent / f"track_{task}.json", "--out")
    except InputError as e:  # TrackError is one
        return fail("track", e)
    report = run_track(plan)
    write_report(out, report)
    print_track_table(report)
    print(headline(report) + f" | wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
