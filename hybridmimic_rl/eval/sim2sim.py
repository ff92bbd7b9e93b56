"""Sim-to-sim evaluation with the paper's five metrics (Sec. IV, metrics (a)-(e), Table V).

``python -m hybridmimic_rl.eval.sim2sim --checkpoint PATH [--runs 5] [--controller-hz 500]``

* ``q_train``: the checkpoint's policy (deterministic mean action) in the task's ``-Play`` twin
  env (no randomisation, no early termination, phase 0), same backend as training (mjc on cpu,
  warp on cuda), for the whole clip. Deterministic on mjc, so it is rolled out once.
* ``q_eval``: the deploy loop (:func:`hybridmimic_rl.eval.deploy.run_deploy`: MuJoCo C, the exported
  ONNX + metadata JSON, the same clip object), optionally with the centroidal controller at 350 Hz
  as on the hardware, once per run with a seeded evaluation-time perturbation of the simulated
  robot (:class:`PerturbCfg`: foot-floor friction and body masses, written into a perturbed MJCF).
* Metrics (a)-(e) (:func:`hybridmimic_rl.eval.metrics.tracking_metrics`) per run, mean ± std over
  the runs (:func:`~hybridmimic_rl.eval.metrics.summarize`).

Falls: a rollout "fell" at the first policy step whose trunk violates BeyondMimic's anchor
terminations against the reference (``|z - z_ref| > 0.25`` m or ``|g_z - g_z,ref| > 0.8``; the
Play twin does not terminate, so this is checked here). A run whose train or eval rollout fell is
scored over the common length before the first fall and flagged ``truncated``; a run with no
common frame, or whose deploy state became non-finite, has no metrics and is left out of the
summary (the report names it).
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from hybridmimic_rl.eval.metrics import BaseTrajectory, TrackingMetrics, summarize, tracking_metrics
from hybridmimic_rl.eval.report import COLUMNS as COLUMNS  # re-exported for the CLI's users
from hybridmimic_rl.eval.report import atomic_write_json, describe_run, markdown_table
from hybridmimic_rl.math.quat_np import quat_to_matrix

REPORT_FORMAT = "hybridmimic-sim2sim-1"


class Sim2SimError(ValueError):
    """Bad input to the evaluation (checkpoint, clip, option); the message names it."""


@dataclass
class PerturbCfg:
    """Evaluation-time perturbation of the simulated robot, sampled per run from ``seed + run``.

    ``friction``: foot-floor sliding friction ``mu ~ U(lo, hi)`` (written to the foot geoms and the
    floor, as the training backend's ``set_foot_friction``); ``mass_scale``: every body's mass and
    rotational inertia times ``U(1 - a, 1 + a)`` (independently per body). ``None`` / 0: off.
    """

    friction: tuple[float, float] | None = (0.8, 1.2)
    mass_scale: float = 0.03
    seed: int = 0

    @property
    def active(self) -> bool:
        return self.friction is not None or self.mass_scale > 0.0


@dataclass
class Sim2SimCfg:
    runs: int = 5
    controller_hz: float = 500.0
    backend: str | None = None  # training-env backend; None: warp on cuda, mjc on cpu
    device: str | None = None  # None: cuda if available
    motion: str | None = None  # clip file / built-in name; None: the checkpoint's
    allow_other_motion: bool = False  # evaluate on a clip other than the training clip
    steps: int | None = None  # policy steps; None: the whole clip
    export_dir: str | None = None  # None: <checkpoint dir>/exported
    perturb: PerturbCfg = field(default_factory=PerturbCfg)
    fall_height: float = 0.25  # m, BeyondMimic's anchor-height termination
    fall_ori: float = 0.8  # BeyondMimic's anchor-orientation termination (projected gravity z)

    def validate(self) -> None:
        if not isinstance(self.runs, int) or self.runs < 1:
            raise Sim2SimError(f"--runs must be an int >= 1, got {self.runs!r}")
        if self.controller_hz <= 0:
            raise Sim2SimError(f"--controller-hz must be > 0, got {self.controller_hz}")
        if self.steps is not None and self.steps < 1:
            raise Sim2SimError(f"--steps must be >= 1, got {self.steps}")
        f = self.perturb.friction
        if f is not None and not (0.0 < f[0] <= f[1]):
            raise Sim2SimError(f"friction range must satisfy 0 < lo <= hi, got {f}")
        if not 0.0 <= self.perturb.mass_scale < 1.0:
            raise Sim2SimError(f"mass scale must be in [0, 1), got {self.perturb.mass_scale}")


# ------------------------------------------------------------------ inputs
def same_clip(a, b) -> bool:
    return (
        a.joint_pos.shape == b.joint_pos.shape
        and float(a.fps) == float(b.fps)
        and np.allclose(a.joint_pos, b.joint_pos, atol=1e-6)
        and np.allclose(a.body_pos_w, b.body_pos_w, atol=1e-6)
    )


def load_inputs(ckpt_path: str | Path, motion: str | None, allow_other_motion: bool = False):
    """Checkpoint + the clip both rollouts use, and whether that clip is the training clip
    (``True`` / ``False`` / ``None``: the training clip cannot be loaded to compare).

    Errors (naming the file) for a bad checkpoint, an unloadable clip, and a ``motion`` that
    differs from the checkpoint's training clip unless ``allow_other_motion``."""
    from hybridmimic_rl.motion.library import load_motion
    from hybridmimic_rl.rl.checkpoint import CheckpointError, load_checkpoint

    try:
        ckpt = load_checkpoint(ckpt_path)
    except CheckpointError as e:
        raise Sim2SimError(str(e)) from e
    trained = ckpt["infos"]["env_cfg"].get("command", {}).get("motion")
    if motion is None and trained is None:
        raise Sim2SimError(f"checkpoint {ckpt_path} names no motion (env_cfg.command.motion); pass --motion")
    try:
        trained_clip = load_motion(trained) if trained is not None else None
    except (OSError, ValueError, KeyError) as e:
        if motion is None:
            raise Sim2SimError(
                f"the checkpoint's training clip {trained!r} cannot be loaded: {e}; pass --motion"
            ) from e
        trained_clip = None
    if motion is None:
        return ckpt, trained_clip, str(trained), True
    try:
        clip = load_motion(motion)
    except (OSError, ValueError, KeyError) as e:
        raise Sim2SimError(f"motion clip {motion!r} cannot be loaded: {e}") from e
    same = None if trained_clip is None else same_clip(clip, trained_clip)
    if same is False and not allow_other_motion:
        raise Sim2SimError(
            f"clip mismatch: --motion {motion!r} is not the clip checkpoint {ckpt_path} was trained on "
            f"({trained!r}); pass --allow-other-motion to evaluate on another clip"
        )
    return ckpt, clip, str(motion), same


def check_clip(clip, meta: dict, name: str) -> None:
    """The clip must describe the robot the policy was exported for (joint and body order)."""
    if list(clip.joint_names) != list(meta["joint_names"]):
        raise Sim2SimError(
            f"clip {name!r}: joint_names {list(clip.joint_names)} differ from the policy metadata's "
            f"{list(meta['joint_names'])}"
        )
    if "body_names" in meta and list(clip.body_names) != list(meta["body_names"]):
        raise Sim2SimError(f"clip {name!r}: body_names differ from the policy metadata's")


def clip_steps(duration: float, policy_dt: float, steps: int | None) -> int:
    """Policy steps that stay inside the clip: the largest k with k dt + dt / 2 <= duration (the
    Play twin's time-out rule), or ``steps`` if given (an error if it runs past the clip)."""
    k_max = int(math.floor(duration / policy_dt - 0.5 + 1e-9))
    if k_max < 1:
        raise Sim2SimError(f"clip of {duration:.3f} s is shorter than one policy step ({policy_dt} s)")
    if steps is not None and steps > k_max:
        raise Sim2SimError(f"--steps {steps} runs past the clip ({k_max} policy steps of {policy_dt} s)")
    return steps if steps is not None else k_max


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


# ------------------------------------------------------------------ q_eval: perturbed MuJoCo C
def sample_perturbation(p: PerturbCfg, run: int, nbody: int) -> dict:
    gen = np.random.default_rng(p.seed + run)
    mu = float(gen.uniform(*p.friction)) if p.friction is not None else None
    a = p.mass_scale
    scale = gen.uniform(1 - a, 1 + a, nbody) if a > 0 else np.ones(nbody)
    return {"seed": p.seed + run, "foot_friction": mu, "mass_scale": [float(s) for s in scale]}


def perturbed_mjcf(model_path: str | Path, pert: dict, out_path: Path) -> Path:
    """Write the robot MJCF with ``pert`` applied (friction of foot geoms + floor, body masses)."""
    import mujoco

    from robots.t1 import constants as C

    spec = mujoco.MjSpec.from_file(str(model_path))
    if len(pert["mass_scale"]) != len(C.BODY_NAMES):
        raise Sim2SimError(f"mass_scale needs {len(C.BODY_NAMES)} values, got {len(pert['mass_scale'])}")
    for name, s in zip(C.BODY_NAMES, pert["mass_scale"], strict=True):
        b = spec.body(name)
        b.mass = b.mass * s
        b.inertia = b.inertia * s
    if pert["foot_friction"] is not None:
        model = mujoco.MjModel.from_xml_path(str(model_path))
        foot_ids = {model.body(b).id for b in C.FOOT_BODIES}
        names = [model.geom(g).name for g in range(model.ngeom) if model.geom_bodyid[g] in foot_ids]
        for gname in [*names, C.FLOOR_GEOM]:
            if not gname:
                raise Sim2SimError(f"{model_path}: an unnamed foot geom cannot be perturbed")
            spec.geom(gname).friction[0] = pert["foot_friction"]
    out_path.write_text(spec.to_xml())
    return out_path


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
        "metrics": None,
    }
    if n > 0:
        out["metrics"] = tracking_metrics(head(train, n), head(eval_, n)).as_dict()
    return out


# ------------------------------------------------------------------ the evaluation
def evaluate(ckpt_path: str | Path, cfg: Sim2SimCfg | None = None, log=print) -> dict:
    """Run q_train once and q_eval ``cfg.runs`` times; the JSON-able report."""
    import torch

    from hybridmimic_rl.eval.deploy import ClipSampler, DeployCfg, run_deploy
    from hybridmimic_rl.rl.export import export_checkpoint, load_metadata
    from robots.t1.constants import BODY_NAMES, T1_XML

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

    log(f"[sim2sim] q_train: {ckpt['infos']['task_id']}-Play twin, {steps} policy steps ...")
    train, _ = train_rollout(ckpt, clip, steps, cfg.backend, device)
    if train.pos.shape[0] < steps:
        log(f"[sim2sim] warning: the train rollout failed (physics) at t = {time[train.pos.shape[0]]:.2f} s")
    refs = [ClipSampler(clip)(float(t)) for t in time]
    ref = BaseTrajectory(
        *(np.array([r[k] for r in refs]) for k in ("base_pos", "base_quat", "base_lin_vel", "base_ang_vel"))
    )
    runs = []
    with tempfile.TemporaryDirectory(prefix="sim2sim_") as tmp:
        for i in range(cfg.runs):
            pert = sample_perturbation(cfg.perturb, i, len(BODY_NAMES)) if cfg.perturb.active else None
            model_path = perturbed_mjcf(T1_XML, pert, Path(tmp) / f"run{i}.xml") if pert else T1_XML
            dcfg = DeployCfg(controller_hz=cfg.controller_hz, steps=steps, model_path=model_path)
            try:
                res = run_deploy(onnx_path, meta_path, clip, dcfg)
                run = score_run(train, res.base, ref, time, cfg)
            except FloatingPointError as e:  # the deploy state blew up: no trajectory to score
                run = {"steps": steps, "common_steps": 0, "truncated": True, "metrics": None, "error": str(e)}
            run["run"], run["perturbation"] = i, pert
            runs.append(run)
            log("[sim2sim] " + describe_run(run))
    scored = [TrackingMetrics(**r["metrics"]) for r in runs if r["metrics"] is not None]
    summary = {k: {"mean": m, "std": sd} for k, (m, sd) in summarize(scored).items()} if scored else None
    return {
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
        "controller_hz": cfg.controller_hz,
        "policy_dt": policy_dt,
        "steps": steps,
        "perturbation": asdict(cfg.perturb) if cfg.perturb.active else None,
        "fall_criterion": {"anchor_height_m": cfg.fall_height, "anchor_ori_gz": cfg.fall_ori},
        "train_steps": int(train.pos.shape[0]),
        "runs": runs,
        "runs_scored": len(scored),
        "any_truncated": any(r["truncated"] for r in runs),
        "summary": summary,
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--checkpoint", required=True)
    p.add_argument("--runs", type=int, default=5)
    p.add_argument(
        "--controller-hz", type=float, default=500.0, help="deploy controller rate (350: hardware)"
    )
    p.add_argument("--out", default=None, help="JSON report (default: <checkpoint dir>/sim2sim.json)")
    p.add_argument("--markdown", action="store_true", help="print the Table V style Markdown table")
    p.add_argument("--motion", default=None, help="clip file / built-in name (default: the checkpoint's)")
    p.add_argument("--allow-other-motion", action="store_true", help="--motion may differ from training's")
    p.add_argument("--steps", type=int, default=None, help="policy steps (default: the whole clip)")
    p.add_argument("--backend", default=None, choices=["mjc", "warp"], help="training-env backend")
    p.add_argument("--device", default=None)
    p.add_argument("--export-dir", default=None, help="ONNX + metadata folder (default: <ckpt dir>/exported)")
    p.add_argument("--friction", type=float, nargs=2, default=(0.8, 1.2), metavar=("LO", "HI"))
    p.add_argument("--mass-scale", type=float, default=0.03, help="body masses x U(1-a, 1+a)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-perturb", action="store_true", help="nominal model in every run")
    a = p.parse_args(argv)
    off = a.no_perturb
    perturb = PerturbCfg(None if off else tuple(a.friction), 0.0 if off else a.mass_scale, a.seed)
    cfg = Sim2SimCfg(
        runs=a.runs, controller_hz=a.controller_hz, backend=a.backend, device=a.device, motion=a.motion,
        allow_other_motion=a.allow_other_motion, steps=a.steps, export_dir=a.export_dir, perturb=perturb,
    )  # fmt: skip
    try:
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
