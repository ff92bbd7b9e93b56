"""Sim-to-sim evaluation with the paper's five metrics (Sec. V, metrics (a)-(e), Table V).

``python -m hybridmimic_rl.eval.sim2sim --checkpoint PATH [--runs 5] [--shift NAME ...]``
``python -m hybridmimic_rl.eval.sim2sim --table CKPT [CKPT ...] --out-dir DIR [--runs 16] [--shift ...]``

* ``q_train``: the checkpoint's policy (deterministic mean action) in the task's ``-Play`` twin
  env (no randomisation, no early termination, phase 0), same backend as training (mjc on cpu,
  warp on cuda), for the whole clip. Deterministic on mjc, so it is rolled out once.
* ``q_eval``: the deploy loop (:func:`hybridmimic_rl.eval.deploy.run_deploy`: MuJoCo C, the exported
  ONNX + metadata JSON, the same clip object), once per run under the named domain shifts of
  :mod:`hybridmimic_rl.eval.shifts` (default ``base``: friction and masses), each sampled per run.
* Metrics (a)-(e) (:func:`hybridmimic_rl.eval.metrics.tracking_metrics`) per run, mean ± std over
  the runs (:func:`~hybridmimic_rl.eval.metrics.summarize`); ``--table``: one Table V cell per
  checkpoint (:mod:`hybridmimic_rl.eval.table`) and the paper's Figs. 3-5
  (:mod:`hybridmimic_rl.eval.figures`). A checkpoint trained on a motion set is evaluated once per
  clip, one table row each (:mod:`hybridmimic_rl.eval.per_clip`; ``--motion CLIP``: one clip).

Falls: a rollout "fell" at the first policy step whose trunk violates BeyondMimic's anchor
terminations against the reference (``|z - z_ref| > 0.25`` m or ``|g_z - g_z,ref| > 0.8``; the
Play twin does not terminate, so this is checked here). A run whose train or eval rollout fell is
scored over the common length before the first fall and flagged ``truncated``; a run with no
common frame, or whose deploy state became non-finite, has no metrics and is left out of the
summary (the report names it). A run "succeeded" when its deploy rollout did not fall.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from hybridmimic_rl.eval.deploy import MODELS, DeployResult
from hybridmimic_rl.eval.inputs import Sim2SimError, check_clip, clip_steps, load_inputs
from hybridmimic_rl.eval.inputs import same_clip as same_clip
from hybridmimic_rl.eval.metrics import BaseTrajectory, TrackingMetrics, summarize, tracking_metrics
from hybridmimic_rl.eval.report import COLUMNS as COLUMNS  # re-exported for the CLI's users
from hybridmimic_rl.eval.report import atomic_write_json, describe_run, markdown_table
from hybridmimic_rl.eval.shifts import MJCF_SHIFTS, ShiftCfg, deploy_overrides, sample_shifts, shifted_mjcf
from hybridmimic_rl.math.quat_np import quat_to_matrix

__all__ = ["COLUMNS", "Sim2SimCfg", "Sim2SimError", "Traces", "check_clip", "clip_steps", "evaluate", "main"]
REPORT_FORMAT = "hybridmimic-sim2sim-2"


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
        if not isinstance(self.runs, int) or self.runs < 1:
            raise Sim2SimError(f"--runs must be an int >= 1, got {self.runs!r}")
        if self.controller_hz is not None and not self.controller_hz > 0:
            raise Sim2SimError(f"--controller-hz must be > 0, got {self.controller_hz}")
        if self.steps is not None and self.steps < 1:
            raise Sim2SimError(f"--steps must be >= 1, got {self.steps}")
        if self.model is not None and self.model not in MODELS:
            raise Sim2SimError(f"--model must be one of {MODELS}, got {self.model!r}")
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
    return out


# ------------------------------------------------------------------ the evaluation
def evaluate_detailed(ckpt_path: str | Path, cfg: Sim2SimCfg | None = None, log=print) -> tuple[dict, Traces]:
    """Run q_train once and q_eval ``cfg.runs`` times; the JSON-able report and the figures' traces."""
    import torch

    from hybridmimic_rl.eval.deploy import ClipSampler, DeployCfg, run_deploy
    from hybridmimic_rl.rl.export import export_checkpoint, load_metadata
    from robots.t1.constants import T1_XML

    cfg = cfg or Sim2SimCfg()
    cfg.validate()
    ckpt, clip, motion, is_trained_clip = load_inputs(ckpt_path, cfg.motion, cfg.allow_other_motion)
    if is_trained_clip is not True:
        log(
            f"[sim2sim] warning: {motion!r} is "
            + ("not" if is_trained_clip is False else "not verified to be")
            + " the training clip"
        )
    device = cfg.device or ("cuda" if torch.cuda.is_available() else "cpu")
    export_dir = Path(cfg.export_dir) if cfg.export_dir else Path(ckpt_path).parent / "exported"
    onnx_path, meta_path = export_checkpoint(ckpt_path, export_dir)
    meta = load_metadata(meta_path)
    check_clip(clip, meta, motion)
    policy_dt = float(meta["policy_dt"])
    steps = clip_steps(ClipSampler(clip).duration, policy_dt, cfg.steps)
    time = policy_dt * np.arange(1, steps + 1)
    hz = cfg.controller_hz if cfg.controller_hz is not None else 500.0
    model = cfg.model or "mujoco"

    log(f"[sim2sim] q_train: {ckpt['infos']['task_id']}-Play twin, {steps} policy steps ...")
    train, _ = train_rollout(ckpt, clip, steps, cfg.backend, device)
    if train.pos.shape[0] < steps:
        log(f"[sim2sim] warning: the train rollout failed (physics) at t = {time[train.pos.shape[0]]:.2f} s")
    refs = [ClipSampler(clip)(float(t)) for t in time]
    ref = BaseTrajectory(
        *(np.array([r[k] for r in refs]) for k in ("base_pos", "base_quat", "base_lin_vel", "base_ang_vel"))
    )
    names = ", ".join(cfg.shifts.names) or "none"
    log(f"[sim2sim] q_eval: {cfg.runs} deploy runs, shifts: {names}")
    runs, first = [], None
    with tempfile.TemporaryDirectory(prefix="sim2sim_") as tmp:
        for i in range(cfg.runs):
            samples = sample_shifts(cfg.shifts, i, float(meta["physics_dt"]), steps * policy_dt)
            mjcf = any(k in samples for k in MJCF_SHIFTS)
            model_path = shifted_mjcf(T1_XML, samples, Path(tmp) / f"run{i}.xml") if mjcf else T1_XML
            kw = {"model": model, **deploy_overrides(samples, hz)}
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
                "physics_dt": deploy_physics_dt(dcfg, meta),
                "obs_delay_steps": dcfg.obs_delay_steps,
                "action_delay_steps": dcfg.action_delay_steps,
                "pushes": len(dcfg.pushes),
            }
            run = {"run": i, **run, "shifts": samples, "deploy": deploy}
            runs.append(run)
            log(f"[sim2sim] {i + 1}/{cfg.runs} " + describe_run(run))
    scored = [TrackingMetrics(**r["metrics"]) for r in runs if r["metrics"] is not None]
    summary = {k: {"mean": m, "std": sd} for k, (m, sd) in summarize(scored).items()} if scored else None
    report = {
        "format": REPORT_FORMAT,
        "checkpoint": str(ckpt_path),
        "task_id": ckpt["infos"]["task_id"],
        "variant": ckpt["infos"]["variant"],
        "motion": motion,
        "trained_motion": ckpt["infos"]["env_cfg"].get("command", {}).get("motion"),
        "is_training_clip": is_trained_clip,
        "train_env": {"backend": cfg.backend or ("warp" if "cuda" in device else "mjc"), "device": device},
        "eval_sim": "mujoco-c deploy loop (ONNX + metadata)",
        "onnx": str(onnx_path),
        "controller_hz": runs[0]["deploy"]["controller_hz"],
        "model": runs[0]["deploy"]["model"],
        "policy_dt": policy_dt,
        "steps": steps,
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
    return report, Traces(time, train, ref, first)


def deploy_physics_dt(dcfg, meta: dict) -> float:
    """The physics step a deploy config runs at (its own, else the metadata's)."""
    return float(dcfg.physics_dt) if dcfg.physics_dt is not None else float(meta["physics_dt"])


def evaluate(ckpt_path: str | Path, cfg: Sim2SimCfg | None = None, log=print) -> dict:
    """:func:`evaluate_detailed`'s report."""
    return evaluate_detailed(ckpt_path, cfg, log)[0]


# ------------------------------------------------------------------ command line
def parser() -> argparse.ArgumentParser:
    from hybridmimic_rl.eval.shifts import SHIFT_NAMES

    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--checkpoint", help="evaluate one checkpoint")
    src.add_argument("--table", nargs="+", metavar="CKPT", help="Table V over checkpoints (task x variant)")
    p.add_argument("--out-dir", default=None, help="--table: where table.md/.csv, runs.csv, figures go")
    p.add_argument("--runs", type=int, default=None, help="runs per checkpoint (default 5; --table: 16)")
    p.add_argument("--shift", nargs="+", default=None, metavar="NAME",
                   help=f"domain shifts: {', '.join(SHIFT_NAMES)}, all, none (default: base)")  # fmt: skip
    p.add_argument("--model", default=None, choices=list(MODELS), help="controller model (default mujoco)")
    p.add_argument("--controller-hz", type=float, default=None, help="deploy controller rate (default 500)")
    p.add_argument("--out", default=None, help="JSON report (default: <checkpoint dir>/sim2sim.json)")
    p.add_argument("--markdown", action="store_true", help="print the Table V style Markdown table")
    p.add_argument("--motion", default=None, help="clip file / built-in name (default: the checkpoint's)")
    p.add_argument("--allow-other-motion", action="store_true", help="--motion may differ from training's")
    p.add_argument("--steps", type=int, default=None, help="policy steps (default: the whole clip)")
    p.add_argument("--backend", default=None, choices=["mjc", "warp"], help="training-env backend")
    p.add_argument("--device", default=None)
    p.add_argument("--export-dir", default=None, help="ONNX + metadata folder (default: <ckpt dir>/exported)")
    p.add_argument("--friction", type=float, nargs=2, default=(0.8, 1.2), metavar=("LO", "HI"), help="base")
    p.add_argument("--mass-scale", type=float, default=0.03, help="base: body masses x U(1-a, 1+a)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-perturb", action="store_true", help="same as --shift none")
    return p


def main(argv: list[str] | None = None) -> int:
    from hybridmimic_rl.eval.shifts import parse_shifts

    a = parser().parse_args(argv)
    try:
        if a.no_perturb and a.shift:
            raise Sim2SimError(f"--no-perturb means --shift none; it contradicts --shift {' '.join(a.shift)}")
        names = parse_shifts(["none"] if a.no_perturb else a.shift or ["base"])
        shifts = ShiftCfg(names=names, seed=a.seed, friction=tuple(a.friction), mass_scale=a.mass_scale)
        runs = a.runs if a.runs is not None else (16 if a.table else 5)
        cfg = Sim2SimCfg(
            runs=runs, controller_hz=a.controller_hz, model=a.model,
            backend=a.backend, device=a.device, motion=a.motion, allow_other_motion=a.allow_other_motion,
            steps=a.steps, export_dir=a.export_dir, shifts=shifts,
        )  # fmt: skip
        if a.table:
            from hybridmimic_rl.eval.table import run_table

            if a.out_dir is None:
                raise Sim2SimError("--table needs --out-dir DIR (table.md, table.csv, runs.csv, fig*.png)")
            if a.export_dir or a.out:
                raise Sim2SimError(
                    "--table writes its exports and JSON under --out-dir; drop --export-dir/--out"
                )
            out = run_table(a.table, cfg, Path(a.out_dir))
            print(out["markdown"])
            print(f"[sim2sim] wrote {', '.join(str(p) for p in out['files'])}")
            return 0
        from hybridmimic_rl.eval import per_clip

        if a.motion is None and per_clip.is_set_checkpoint(a.checkpoint):  # one report row per clip
            return per_clip.sim2sim_main(a.checkpoint, cfg, a.out, a.markdown)
        report = evaluate(a.checkpoint, cfg)
    except Sim2SimError as e:
        print(f"sim2sim: error: {e}", file=sys.stderr)
        return 2
    out = Path(a.out) if a.out else Path(a.checkpoint).parent / "sim2sim.json"
    atomic_write_json(out, report)
    if a.markdown:
        print(markdown_table(report))
    print(f"[sim2sim] wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
