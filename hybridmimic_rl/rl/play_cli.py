"""``python play.py --checkpoint PATH``: run a policy in the Play twin of its task and log to rerun.

The task comes from the checkpoint (``<task>-Play``: no randomisation, no early termination, phase
0), ``--task`` overrides it (same variant and motion required); ``--import MODULE`` first imports
a module that registers tasks of its own (a user's task). The env fields that shape the
policy's inputs/outputs (variant, actions, controller, observations.history, decimation,
physics_dt, command.motion) are taken from the checkpoint so a run trained with overrides plays
with the same ones. Headless runs save an ``.rrd`` (default ``<checkpoint dir>/play.rrd``).

A policy trained on a motion set plays its set (each episode on a clip drawn by weight) unless
``--clip NAME`` picks one clip of the set or ``--clip A,B,C`` a sequence played back to back with
``--blend`` seconds of blend between clips (:mod:`hybridmimic_rl.motion.sequence`; the episode is
made as long as the sequence). The recording names the clip being tracked (entity ``clip``).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import torch

from hybridmimic_rl.rl.policy import load_policy


def run_play(
    ckpt_path: str,
    task: str | None = None,
    backend: str | None = None,
    steps: int | None = None,
    out: str | None = None,
    serve: bool = False,
    device: str | None = None,
    motion: str | None = None,
    path_every: int = 10,
    clips: str | None = None,
    blend_s: float = 0.5,
) -> dict:
    """Roll the deterministic policy out for ``steps`` policy steps and log every step to rerun;
    ``clips``: a clip of the policy's motion set, or a comma-separated sequence of them."""
    from hybridmimic_rl.envs.mimic_env import MimicEnv
    from hybridmimic_rl.viz import rerun_log as V
    from hybridmimic_rl.viz.blueprint import play_blueprint

    device = device or ("cuda" if torch.cuda.is_available() else "cpu")
    policy, env_cfg = load_policy(ckpt_path, task=task, backend=backend, device=device, motion=motion)
    task = policy.task
    env, segments = _play_env(MimicEnv, env_cfg, clips, blend_s)
    steps = steps or int(env.max_episode_length)
    if out is None and not serve:
        out = str(Path(ckpt_path).parent / "play.rrd")
    rec = V.init_recording(f"hybridmimic_{task}", out=out, serve=serve)
    rec.send_blueprint(play_blueprint())  # opens with the scene + Fig. 4/5 plot layout
    V.log_body_geoms(rec, "world/robot", V.geoms_from_model(env.sim.mj_model))
    V.log_body_geoms(rec, "world/reference", V.geoms_from_model(env.sim.mj_model), color=V.GHOST_COLOR)
    V.log_series_styles(rec)
    parents = V.body_parents(env.sim.mj_model)
    hybrid = env_cfg.is_hybrid
    thr = env_cfg.rewards.contact_force_threshold
    obs = env.get_observations()
    base_path, ref_path, rewards, tracked = [], [], [], []
    t0 = time.time()
    for k in range(steps):
        obs, rew, _dones, _extras = env.step(policy(obs))
        rewards.append(float(rew[0]))
        s, ref = env.sim, env.ref
        V.set_step(rec, k + 1, (k + 1) * env.dt)
        tracked.append(_tracked(env, segments))
        if k == 0 or tracked[-1] != tracked[-2]:
            V.log_clip_name(rec, tracked[-1])
        V.log_body_poses(rec, "world/robot", _np(s.body_pos_w[0]), _np(s.body_quat_w[0]))
        V.log_body_poses(rec, "world/reference", _np(ref.body_pos_w[0]), _np(ref.body_quat_w[0]))
        V.log_skeleton(rec, "world/robot", _np(s.body_pos_w[0]), parents)
        V.log_skeleton(rec, "world/reference", _np(ref.body_pos_w[0]), parents, color=V.GHOST_COLOR)
        base_path.append(_np(s.body_pos_w[0, 0]))
        ref_path.append(_np(ref.body_pos_w[0, 0]))
        V.log_base(rec, base_path[-1], ref_path[-1])
        if k % path_every == 0 or k == steps - 1:
            V.log_paths(rec, np.array(base_path), np.array(ref_path))
        fz = _np(s.foot_normal_force[0])
        V.log_grf_contact(
            rec,
            fz,
            _np(env.F_star[0, :, 2]) if hybrid else None,
            _np(env.w[0]) if hybrid else None,
            (fz > thr).astype(np.float64),
        )
        V.log_knees(
            rec, _np(env.u_ff[0]) if hybrid else None, _np(env.u_ref[0]) if hybrid else None, _np(env.u[0])
        )
    wall = time.time() - t0
    err = np.linalg.norm(np.array(base_path) - np.array(ref_path), axis=-1)
    rec.flush()
    env.close()
    return {
        "task": task,
        "steps": steps,
        "out": out,
        "mean_reward": float(np.mean(rewards)),
        "mean_base_pos_error": float(err.mean()),
        "wall_s": wall,
        "clips": tracked,  # the clip (or blend) tracked at each step
    }


def _play_env(make, env_cfg, clips: str | None, blend_s: float):
    """The Play env, and the segments of a ``--clip`` sequence (None: the env's own clips)."""
    if clips is None:
        return make(env_cfg), None
    from hybridmimic_rl.motion.motion_set import ClipSet
    from hybridmimic_rl.motion.sequence import load_set_clips

    clip, segments = load_set_clips(str(env_cfg.command.motion), clips, blend_s)
    tc = env_cfg.terminations  # the whole sequence is one episode
    tc.max_episode_s = max(tc.max_episode_s, clip.duration + env_cfg.policy_dt)
    return make(env_cfg, clip=ClipSet((clips,), (clip,), (1.0,))), segments


def _tracked(env, segments) -> str:
    """Name of what env 0 tracks now: its clip of the set, or the sequence's segment at its phase."""
    if segments is None:
        return env.clip_names[int(env.clip_idx[0])]
    from hybridmimic_rl.motion.sequence import segment_at

    return segment_at(segments, float(env.phase_s[0])).name


def _clips_note(tracked: list[str]) -> str:
    """`` | tracked a, a->b, b`` when more than one clip (or a blend) was tracked."""
    runs = [n for i, n in enumerate(tracked) if i == 0 or n != tracked[i - 1]]
    return f" | tracked {', '.join(runs)}" if len(set(runs)) > 1 else ""


def _np(x: torch.Tensor) -> np.ndarray:
    return x.detach().cpu().double().numpy()


def main(argv: list[str] | None = None) -> int:
    from hybridmimic_rl.motion.cli import OneLineParser

    p = OneLineParser(prog="play.py", description=__doc__.split("\n")[0])
    p.add_argument("--checkpoint", required=True)
    p.add_argument("--task", default=None, help="task id (default: <checkpoint task>-Play)")
    p.add_argument(
        "--import", dest="imports", action="append", default=[], metavar="MODULE",
        help="import a module that registers its own tasks first (dotted name or .py path; repeatable)",
    )  # fmt: skip
    p.add_argument("--backend", default=None, choices=["mjc", "warp"])
    p.add_argument("--device", default=None)
    p.add_argument("--steps", type=int, default=None, help="policy steps (default: one episode)")
    p.add_argument("--motion", default=None, help="clip file / built-in name (default: the checkpoint's)")
    p.add_argument(
        "--clip", default=None, metavar="NAME[,NAME...]",
        help="a motion-set policy: play this clip of its set, or these clips back to back",
    )  # fmt: skip
    p.add_argument("--blend", type=float, default=0.5, help="--clip sequences: blend between clips (s)")
    p.add_argument(
        "--out", default=None, help=".rrd file (default: <checkpoint dir>/play.rrd unless --serve)"
    )
    p.add_argument("--serve", action="store_true", help="serve the rerun web viewer")
    p.add_argument("--export", action="store_true", help="also export ONNX + metadata next to the checkpoint")
    a = p.parse_args(argv)
    try:  # TaskRegistrationError (a ValueError): a bad --import module or $HYBRIDMIMIC_CLIPS folder
        import tasks

        tasks.import_modules(a.imports)
    except ValueError as e:
        p.error(str(e))
    from hybridmimic_rl.motion.motion_set import MotionSetError
    from hybridmimic_rl.rl.checkpoint import CheckpointError
    from hybridmimic_rl.rl.preflight import InputError, check_clip, check_device, fail

    if a.steps is not None and a.steps < 1:
        return fail("play.py", f"argument --steps: must be a positive number of policy steps, got {a.steps}")
    try:  # bad inputs: one line on stderr, exit 2, before a recording or an export is written
        if a.device is not None:
            check_device(a.device, "--device")
        if a.motion is not None:
            check_clip(a.motion, "--motion")
        if a.blend < 0:
            raise InputError(f"--blend {a.blend}: must be >= 0 s")
        if a.export:
            from hybridmimic_rl.rl.export import export_checkpoint

            onnx_path, meta_path = export_checkpoint(a.checkpoint)
            print(f"[play] exported {onnx_path} and {meta_path}")
        res = run_play(a.checkpoint, a.task, a.backend, a.steps, a.out, a.serve, a.device, a.motion,
                       clips=a.clip, blend_s=a.blend)  # fmt: skip
    except (CheckpointError, InputError, MotionSetError) as e:
        return fail("play.py", e)
    print(
        f"[play] {res['task']}: {res['steps']} steps in {res['wall_s']:.1f}s | mean reward "
        f"{res['mean_reward']:.4f} | mean base position error {res['mean_base_pos_error']:.3f} m"
        + _clips_note(res["clips"])
        + (f" | saved {res['out']}" if res["out"] else "")
    )
    if a.serve:
        print("[play] web viewer running; Ctrl-C to quit")
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass
    return 0
