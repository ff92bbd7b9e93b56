"""Sim-to-sim evaluation with the paper's five metrics (Sec. V, metrics (a)-(e), Table V): the library.

The command line is :mod:`hybridmimic_rl.eval.sim2sim` (``python -m hybridmimic_rl.eval.sim2sim``);
Table V over several checkpoints is :mod:`hybridmimic_rl.eval.table`. Both import this module.

* ``q_train``: the checkpoint's policy (deterministic mean action) in the task's ``-Play`` twin
  env (no randomisation, no early termination, phase 0), same backend as training (mjc on cpu,
  warp on cuda), for the whole clip. Deterministic on mjc, so it is rolled out once.
* ``q_eval``: the deploy loop (:func:`hybridmimic_rl.eval.deploy.run_deploy`: MuJoCo C, the exported
  ONNX + metadata JSON, the same clip object), once per run under the named domain shifts of
  :mod:`hybridmimic_rl.eval.shifts` (default ``base``: friction and masses), each sampled per run.
* Metrics (a)-(e) (:func:`hybridmimic_rl.eval.metrics.tracking_metrics`) per run, mean ± std over
  the runs (:func:`~hybridmimic_rl.eval.metrics.summarize`); beside them, not a Table V metric,
  each rollout's travel along the reference over the scored frames (``travel``:
  :func:`hybridmimic_rl.eval.travel.travel_ratio_np`), which the q_train vs q_eval metrics
  cannot show.

Two phases: :func:`plan_evaluation` checks every input (checkpoint, clip, options, each run's
sampled shifts against the deploy loop, the export folder) and writes nothing;
:func:`run_evaluation` exports the policy and runs the rollouts. :func:`evaluate_detailed` is both.

Falls: a rollout "fell" at the first policy step whose trunk violates BeyondMimic's anchor
terminations against the reference (``|z - z_ref| > 0.25`` m or ``|g_z - g_z,ref| > 0.8``; the
Play twin does not terminate, so this is checked here). A run whose train or eval rollout fell is
scored over the common length before the first fall and flagged ``truncated``; a run with no
common frame, or whose deploy state became non-finite, has no metrics and is left out of the
summary (the report names it). A run "succeeded" when its deploy rollout did not fall.
"""

from __future__ import annotations

import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hybridmimic_rl.eval.deploy import MODELS, DeployResult
from hybridmimic_rl.eval.inputs import Sim2SimError, check_clip, clip_steps, load_inputs
from hybridmimic_rl.eval.metrics import BaseTrajectory, TrackingMetrics, summarize, tracking_metrics
from hybridmimic_rl.eval.preflight import check_count, check_real
from hybridmimic_rl.eval.report import describe_run
from hybridmimic_rl.eval.shifts import MJCF_SHIFTS, ShiftCfg
from hybridmimic_rl.eval.travel import travel_ratio_np
from hybridmimic_rl.math.quat_np import quat_to_matrix
from hybridmimic_rl.rl.preflight import InputError

__all__ = [
    "Plan", "Sim2SimCfg", "Traces", "evaluate", "evaluate_detailed", "plan_evaluation", "run_evaluation",
]  # fmt: skip
REPORT_FORMAT = "hybridmimic-sim2sim-2"
EXPORT_FILES = ("policy.onnx", "policy.json")


@dataclass
class Sim2SimCfg:
    """One evaluation: runs, the deploy controller's rate and model, the clip, the shifts."""

    runs: int = 5
    controller_hz: float | None = None  # None: 500 Hz (the rate shift: 350)
    model: str | None = None  # controller model terms: MODELS; None: mujoco (the model shift: kinematic)
    backend: str | None = None  # training-env backend; None: warp on cuda, mjc on cpu
    device: str | None = None  # None: cuda if available
    motion: str | None = None  # clip file / built-in name; None: the checkpoint's
    allow_other_motion: bool = False  # evaluate on a clip other than the training clip
    steps: int | None = None  # policy steps; None: the whole clip
    export_dir: str | None = None  # None: <checkpoint dir>/exported
    shifts: ShiftCfg = field(default_factory=ShiftCfg)
    fall_height: float = 0.25  # m, BeyondMimic's anchor-height termination
    fall_ori: float = 0.8  # BeyondMimic's anchor-orientation termination (projected gravity z)
    record_first_run: bool = False  # keep run 0's per-physics-step logs (the figures)

    def validate(self) -> None:
        """Each option's range and the contradictions between them (:class:`Sim2SimError`)."""
        try:
            check_count(self.runs, "--runs")
            if self.controller_hz is not None:
                check_real(self.controller_hz, "--controller-hz", lo=0.0, lo_open=True)
            if self.steps is not None:
                check_count(self.steps, "--steps")
            check_real(self.fall_height, "fall_height", lo=0.0, lo_open=True)
            check_real(self.fall_ori, "fall_ori", lo=0.0, lo_open=True)
        except InputError as e:
            raise Sim2SimError(str(e)) from None
        if self.model is not None and self.model not in MODELS:
            raise Sim2SimError(f"--model must be one of {MODELS}, got {self.model!r}")
        if self.backend is not None and self.backend not in ("mjc", "warp"):
            raise Sim2SimError(f"--backend must be 'mjc' or 'warp', got {self.backend!r}")
        self.shifts.validate()
        names = self.shifts.names
        if "rate" in names and self.controller_hz is not None and self.controller_hz != self.shifts.rate_hz:
            raise Sim2SimError(
                f"--shift rate runs the controller at {self.shifts.rate_hz} Hz; --controller-hz "
                f"{self.controller_hz} contradicts it"
            )
        if "model" in names and self.model == "mujoco":
            raise Sim2SimError(
                "--shift model feeds the controller the kinematic model; --model mujoco contradicts it"
            )


@dataclass
class Traces:
    """What the figures need from one evaluation: the policy-step instants, the train rollout,
    the reference, and run 0's deploy rollout (``None`` if it blew up)."""

    time: np.ndarray
    train: BaseTrajectory
    ref: BaseTrajectory
    deploy: DeployResult | None


@dataclass
class Plan:
    """One checked evaluation: what :func:`run_evaluation` runs (nothing of it is written yet)."""

    ckpt_path: Path
    ckpt: dict
    meta: dict  # the deploy metadata the export will write
    clip: Any
    motion: str
    is_trained_clip: bool | None
    device: str
    steps: int
    samples: list[dict]  # per run: the sampled shifts
    deploy_kw: list[dict]  # per run: the DeployCfg fields (without model_path / steps)
    export_dir: Path

    @property
    def variant(self) -> str:
        return str(self.ckpt["infos"]["variant"])

    @property
    def policy_dt(self) -> float:
        return float(self.meta["policy_dt"])


# ------------------------------------------------------------------ q_train: the Play twin
def train_rollout(
    ckpt: dict, clip, steps: int, backend: str | None, device: str
) -> tuple[BaseTrajectory, np.ndarray]:
    """Deterministic policy in the task's Play twin from phase 0: the base trajectory and the joint
    positions ``(T, n)`` after every policy step."""
    from hybridmimic_rl.envs.mimic_env import MimicEnv
    from hybridmimic_rl.rl.policy import load_policy

    policy, env_cfg = load_policy(ckpt, backend=backend, device=device)
    env_cfg.terminations.max_episode_s = max(
        env_cfg.terminations.max_episode_s, (steps + 1) * env_cfg.policy_dt
    )
    env = MimicEnv(env_cfg, clip=clip)
    try:
        obs = env.get_observations()
        rec: list[np.ndarray] = []
        nq = int(env.sim.qpos.shape[1])
        for _ in range(steps):
            obs, _rew, dones, _extras = env.step(policy(obs))
            if bool(dones[0]):  # physics failure (time-outs cannot happen inside clip_steps): state reset
                break
            s = env.sim
            rec.append(np.concatenate([s.qpos[0].double().cpu().numpy(), s.qvel[0].double().cpu().numpy()]))
    finally:
        env.close()
    if not rec:
        raise Sim2SimError("the train rollout (Play twin) failed at its first policy step (physics failure)")
    states = np.asarray(rec)
    return base_from_states(states, nq), states[:, 7:nq]


def base_from_states(states: np.ndarray, nq: int) -> BaseTrajectory:
    """Base trajectory from stacked ``[qpos; qvel]``: world position, quaternion, world linear
    velocity (free-joint qvel[:3]) and world angular velocity (R qvel[3:6]), as the deploy loop."""
    qpos, qvel = states[:, :nq], states[:, nq:]
    R = quat_to_matrix(qpos[:, 3:7])
    return BaseTrajectory(qpos[:, :3], qpos[:, 3:7], qvel[:, :3], np.einsum("tij,tj->ti", R, qvel[:, 3:6]))


# ------------------------------------------------------------------ falls and one run's score
def fall_index(base: BaseTrajectory, ref: BaseTrajectory, height: float, ori: float) -> int | None:
    """First frame violating the anchor-height / anchor-orientation terminations, else None."""
    dz = np.abs(base.pos[:, 2] - ref.pos[:, 2])
    gz = -quat_to_matrix(base.quat)[:, 2, 2]  # z of gravity (0,0,-1) in the trunk frame
    gz_ref = -quat_to_matrix(ref.quat)[:, 2, 2]
    bad = (dz > height) | (np.abs(gz - gz_ref) > ori)
    return int(np.argmax(bad)) if bad.any() else None


def head(t: BaseTrajectory, n: int) -> BaseTrajectory:
    """The first ``n`` frames of a trajectory."""
    return BaseTrajectory(t.pos[:n], t.quat[:n], t.lin_vel[:n], t.ang_vel[:n])


def score_run(
    train: BaseTrajectory, eval_: BaseTrajectory, ref: BaseTrajectory, time: np.ndarray, cfg: Sim2SimCfg
) -> dict:
    """Metrics over the common length before the first fall of either rollout (flagged)."""
    T = min(train.pos.shape[0], eval_.pos.shape[0])  # train ends early only on a physics failure
    f_train = fall_index(head(train, T), head(ref, T), cfg.fall_height, cfg.fall_ori)
    f_eval = fall_index(head(eval_, T), head(ref, T), cfg.fall_height, cfg.fall_ori)
    n = min(x for x in (T, f_train, f_eval) if x is not None)
    out = {
        "steps": len(time),
        "train_fell_at_s": None if f_train is None else float(time[f_train]),
        "eval_fell_at_s": None if f_eval is None else float(time[f_eval]),
        "common_steps": n,
        "truncated": n < len(time),
        "success": f_eval is None,
        "metrics": None,
    }
    if n > 0:
        out["metrics"] = tracking_metrics(head(train, n), head(eval_, n)).as_dict()
        # not a Table V metric: how far each rollout went along the reference (eval/travel.py)
        out["travel"] = {w: travel_ratio_np(t.pos[:n], ref.pos[:n]) for w, t in (("train", train),
                                                                               ("eval", eval_))}
    return out


# ------------------------------------------------------------------ phase 1: every input checked
def plan_evaluation(ckpt_path: str | Path, cfg: Sim2SimCfg | None = None) -> Plan:
    """Check everything an evaluation needs before it runs; :class:`Sim2SimError` names the first
    problem. Nothing is written: the checkpoint (loads, its sizes fit its variant, its task is
    known), the clip (loads, is the training clip unless allowed, fits the policy's robot,
    ``--steps`` within it), the device and backend, every run's sampled shifts as deploy settings
    (the physics step divides the policy step, the controller rate is at most the physics rate,
    the latency range holds a physics step) and the export folder."""
    import torch

    from hybridmimic_rl.eval.deploy import ClipSampler, DeployCfg, physics_decimation
    from hybridmimic_rl.eval.preflight import check_out_dir, check_policy_checkpoint
    from hybridmimic_rl.eval.shifts import deploy_overrides, sample_shifts
    from hybridmimic_rl.rl.checkpoint import CheckpointError
    from hybridmimic_rl.rl.policy import policy_env_cfg
    from hybridmimic_rl.rl.preflight import check_device

    cfg = cfg or Sim2SimCfg()
    cfg.validate()
    try:
        ckpt, meta = check_policy_checkpoint(ckpt_path)
        device = cfg.device or ("cuda" if torch.cuda.is_available() else "cpu")
        check_device(device, "--device")
        policy_env_cfg(ckpt, backend=cfg.backend, device=device, path=ckpt_path)
    except (CheckpointError, InputError, ValueError) as e:  # ValueError: the Play twin's config refuses
        raise Sim2SimError(str(e)) from None
    _, clip, motion, is_trained_clip = load_inputs(ckpt_path, cfg.motion, cfg.allow_other_motion, ckpt)
    check_clip(clip, meta, motion)
    policy_dt = float(meta["policy_dt"])
    steps = clip_steps(ClipSampler(clip).duration, policy_dt, cfg.steps)
    hz = cfg.controller_hz if cfg.controller_hz is not None else 500.0
    samples, kws = [], []
    for i in range(cfg.runs):
        s = sample_shifts(cfg.shifts, i, float(meta["physics_dt"]), steps * policy_dt)
        kw = {"model": cfg.model or "mujoco", **deploy_overrides(s, hz)}
        dt = float(kw.get("physics_dt", meta["physics_dt"]))
        try:
            physics_decimation(policy_dt, dt)
            DeployCfg(steps=steps, **kw).validate()
        except ValueError as e:
            raise Sim2SimError(f"run {i}: {e}") from None
        if meta["controller"] is not None and kw["controller_hz"] > 1.0 / dt + 1e-9:
            raise Sim2SimError(
                f"--controller-hz {kw['controller_hz']:g}: above the physics rate of {1.0 / dt:g} Hz "
                f"(physics step {dt:g} s); the controller ticks at most once per physics step"
            )
        samples.append(s)
        kws.append(kw)
    export_dir = Path(cfg.export_dir) if cfg.export_dir else Path(ckpt_path).parent / "exported"
    try:
        check_out_dir(export_dir, "--export-dir", EXPORT_FILES)
    except InputError as e:
        raise Sim2SimError(str(e)) from None
    return Plan(Path(ckpt_path), ckpt, meta, clip, motion, is_trained_clip, device, steps, samples, kws,
                export_dir)  # fmt: skip


# ------------------------------------------------------------------ phase 2: export and roll out
def run_evaluation(plan: Plan, cfg: Sim2SimCfg, log=print) -> tuple[dict, Traces]:
    """Export the policy, run q_train once and q_eval once per planned run; the JSON-able report
    and the figures' traces."""
    from hybridmimic_rl.eval.deploy import ClipSampler, DeployCfg, run_deploy
    from hybridmimic_rl.eval.shifts import shifted_mjcf
    from hybridmimic_rl.rl.export import export_checkpoint
    from robots.t1.constants import T1_XML

    ckpt, clip, steps, policy_dt = plan.ckpt, plan.clip, plan.steps, plan.policy_dt
    if plan.is_trained_clip is not True:
        log(
            f"[sim2sim] warning: {plan.motion!r} is "
            + ("not" if plan.is_trained_clip is False else "not verified to be")
            + " the training clip"
        )
    onnx_path, meta_path = export_checkpoint(plan.ckpt_path, plan.export_dir)
    time = policy_dt * np.arange(1, steps + 1)
    log(f"[sim2sim] q_train: {ckpt['infos']['task_id']}-Play twin, {steps} policy steps ...")
    train, _ = train_rollout(ckpt, clip, steps, cfg.backend, plan.device)
    if train.pos.shape[0] < steps:
        log(f"[sim2sim] warning: the train rollout failed (physics) at t = {time[train.pos.shape[0]]:.2f} s")
    refs = [ClipSampler(clip)(float(t)) for t in time]
    ref = BaseTrajectory(
        *(np.array([r[k] for r in refs]) for k in ("base_pos", "base_quat", "base_lin_vel", "base_ang_vel"))
    )
    log(f"[sim2sim] q_eval: {cfg.runs} deploy runs, shifts: {', '.join(cfg.shifts.names) or 'none'}")
    runs, first = [], None
    with tempfile.TemporaryDirectory(prefix="sim2sim_") as tmp:
        for i, (samples, kw) in enumerate(zip(plan.samples, plan.deploy_kw, strict=True)):
            mjcf = any(k in samples for k in MJCF_SHIFTS)
            model_path = shifted_mjcf(T1_XML, samples, Path(tmp) / f"run{i}.xml") if mjcf else T1_XML
            rec = cfg.record_first_run and i == 0
            dcfg = DeployCfg(steps=steps, model_path=model_path, record_physics=rec, **kw)
            try:
                res = run_deploy(onnx_path, meta_path, clip, dcfg)
                run = score_run(train, res.base, ref, time, cfg)
                first = res if i == 0 else first
            except FloatingPointError as e:  # the deploy state blew up: no trajectory to score
                run = {"steps": steps, "common_steps": 0, "truncated": True, "success": False,
                       "metrics": None, "error": str(e)}  # fmt: skip
            deploy = {
                "controller_hz": dcfg.controller_hz,
                "model": dcfg.model,
                "physics_dt": float(plan.meta["physics_dt"] if dcfg.physics_dt is None else dcfg.physics_dt),
                "obs_delay_steps": dcfg.obs_delay_steps,
                "action_delay_steps": dcfg.action_delay_steps,
                "pushes": len(dcfg.pushes),
            }
            run = {"run": i, **run, "shifts": samples, "deploy": deploy}
            runs.append(run)
            log(f"[sim2sim] {i + 1}/{cfg.runs} " + describe_run(run))
    return _report(plan, cfg, onnx_path, train, runs), Traces(time, train, ref, first)


def _report(plan: Plan, cfg: Sim2SimCfg, onnx_path: Path, train: BaseTrajectory, runs: list[dict]) -> dict:
    """The JSON report (docs/EVAL.md, "JSON report")."""
    infos = plan.ckpt["infos"]
    scored = [TrackingMetrics(**r["metrics"]) for r in runs if r["metrics"] is not None]
    summary = {k: {"mean": m, "std": sd} for k, (m, sd) in summarize(scored).items()} if scored else None
    return {
        "format": REPORT_FORMAT,
        "checkpoint": str(plan.ckpt_path),
        "task_id": infos["task_id"],
        "variant": infos["variant"],
        "motion": plan.motion,
        "trained_motion": infos["env_cfg"].get("command", {}).get("motion"),
        "is_training_clip": plan.is_trained_clip,
        "train_env": {"backend": cfg.backend or ("warp" if "cuda" in plan.device else "mjc"),
                      "device": plan.device},  # fmt: skip
        "eval_sim": "mujoco-c deploy loop (ONNX + metadata)",
        "onnx": str(onnx_path),
        "controller_hz": runs[0]["deploy"]["controller_hz"],
        "model": runs[0]["deploy"]["model"],
        "policy_dt": plan.policy_dt,
        "steps": plan.steps,
        "shifts": list(cfg.shifts.names),
        "shift_cfg": asdict(cfg.shifts),
        "fall_criterion": {"anchor_height_m": cfg.fall_height, "anchor_ori_gz": cfg.fall_ori},
        "train_steps": int(train.pos.shape[0]),
        "runs": runs,
        "runs_scored": len(scored),
        "successes": sum(bool(r["success"]) for r in runs),
        "any_truncated": any(r["truncated"] for r in runs),
        "summary": summary,
    }


def evaluate_detailed(ckpt_path: str | Path, cfg: Sim2SimCfg | None = None, log=print) -> tuple[dict, Traces]:
    """:func:`plan_evaluation` then :func:`run_evaluation`: the report and the figures' traces."""
    cfg = cfg or Sim2SimCfg()
    return run_evaluation(plan_evaluation(ckpt_path, cfg), cfg, log)


def evaluate(ckpt_path: str | Path, cfg: Sim2SimCfg | None = None, log=print) -> dict:
    """:func:`evaluate_detailed`'s report."""
    return evaluate_detailed(ckpt_path, cfg, log)[0]
