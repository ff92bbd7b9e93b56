"""From each start phase, how long does an episode last, and which termination ends it?

Two actors on the task's env (MuJoCo C on the CPU, randomisation and observation noise off,
terminations evaluated every step): the *reference-PD* tracker (``q_cmd = q_ref`` of each
step's observation, the other actions 0: the open-loop reference, whether the start states and
the clip are feasible for the PD alone) and, with ``--checkpoint``, the trained policy (its
deterministic action). For a hybrid variant, ``--xdot reference`` makes the reference-PD tracker's
``xdot_cmd`` the reference trunk's velocity (linear and angular, world) instead of 0: whether a
zero centroidal velocity command (eq. 10, ``xddot_cmd = K_vel (xdot_cmd - xdot)``) holds the
robot back from the reference's travel. Prints, per start phase, the steps each survived (of
``--steps``), the terminations that fired first and the travel along the reference.

    python scripts/refpd_probe.py --task T1-WalkToKneel-BeyondMimic --phases 7.0:10.0:0.15 --steps 25
    python scripts/refpd_probe.py --task T1-WalkToKneel-Hybrid --phases 0:1:1 --steps 499 --xdot reference
    python scripts/refpd_probe.py --checkpoint runs/wtk_bm/model_326.pt --phases 7.0:10.0:0.15 --steps 25
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def force_starts(env, phases: torch.Tensor, who: str):
    """Switch the env's terminations off and reset every env to its start phase ``phases (N,)``
    (one zero-action step through the env's own reset); returns that step's observations.
    ``who`` names the caller in the error raised when an env was not reset."""
    from hybridmimic_rl.eval.per_clip import SpreadStarts

    N = env.num_envs
    env.cfg.terminations.enabled = False
    env.sampler = SpreadStarts(phases.float())
    env.episode_length_buf = torch.full((N,), int(env.max_episode_length), dtype=torch.long)
    obs, _, dones, _ = env.step(torch.zeros(N, env.num_actions))
    if not bool(dones.all()):
        raise RuntimeError(f"{who}: the forcing step did not reset every env to its start phase")
    return obs


def fired_terminations(env) -> dict[str, torch.Tensor]:
    """The env's termination terms ``{name: (N,) bool}`` at the current state, evaluated with the
    terminations switched on for the call only (they stay off, so that no env is reset)."""
    tc = env.cfg.terminations
    tc.enabled = True
    terms = env.termination_terms()
    tc.enabled = False
    return terms


def xdot_action(env, world: torch.Tensor) -> torch.Tensor:
    """The raw ``xdot_cmd`` action rows (N, 6) that ``process_actions`` decodes to the world
    ``[v; omega]`` ``world (N, 6)`` (before any ``xdot_base`` addition): rotated into the heading
    frame of ``sim.qpos``'s base quaternion, as the env decodes it, and divided by the scale."""
    from hybridmimic_rl.math.quat import quat_apply_inverse, yaw_quat

    yaw = yaw_quat(env.sim.qpos[:, 3:7])
    v = [quat_apply_inverse(yaw, world[:, k : k + 3]) for k in (0, 3)]
    return torch.cat(v, -1) / env.scales.xdot_scale


def probe(env, act, phases: list[float], steps: int) -> list[tuple]:
    """``(steps survived, the terminations that fired first, travel ratio, xdot)`` per start phase;
    ``act(obs) -> actions``; the travel ratio (:func:`~hybridmimic_rl.eval.travel.travel_ratio_np`)
    is the anchor's along the reference's up to that end (None: the reference moved < 0.1 m);
    ``xdot``: for a hybrid variant, the mean over those steps of the commanded ``xdot_cmd`` and of
    the reference trunk's velocity along the reference's horizontal travel, m/s (None: no
    ``xdot_cmd`` or no travel).
    The env runs with its terminations switched off (no env is reset mid-probe); they
    are evaluated after every step, and an env's first firing step is its episode's end."""
    from hybridmimic_rl.eval.travel import travel_ratio_np

    N = env.num_envs
    obs = force_starts(env, torch.tensor(phases), "probe")
    out: list[tuple[int, list[str]] | None] = [None] * N
    start = [env.sim.body_pos_w[:, 0, :2].clone(), env.ref.body_pos_w[:, 0, :2].clone()]
    last = [x.clone() for x in start]
    hybrid = env.cfg.is_hybrid
    v_sum, n_live = torch.zeros(N, 2, 2), torch.zeros(N)  # (cmd, ref) xy velocity sums over live steps
    for k in range(steps):
        with torch.inference_mode():
            a = act(obs)
        obs, _, _, extras = env.step(a)
        ended = extras["time_outs"].bool()
        for i in torch.nonzero(ended).flatten().tolist():
            if out[i] is None:  # reached the clip's end (the env is reset now)
                out[i] = (k + 1, ["time_out"])
        live = torch.tensor([o is None for o in out]) & ~ended
        if hybrid:
            v = torch.stack([env.controller.cmd.xdot_cmd[:, :2], env.ref.body_lin_vel_w[:, 0, :2]], 1)
            v_sum += torch.where(live[:, None, None], v.cpu(), torch.zeros_like(v_sum))
            n_live += live.float()
        for j, now in enumerate((env.sim.body_pos_w[:, 0, :2], env.ref.body_pos_w[:, 0, :2])):
            last[j] = torch.where(live[:, None], now, last[j])
        terms = fired_terminations(env)
        for i in range(N):
            fired = [name for name, v in terms.items() if bool(v[i])]
            if out[i] is None and fired:
                out[i] = (k + 1, fired)
    ends = [torch.stack([s, e], dim=1).double().numpy() for s, e in zip(start, last, strict=True)]
    ratios = [travel_ratio_np(ends[0][i], ends[1][i]) for i in range(N)]
    way = last[1] - start[1]  # the reference's horizontal travel
    xdot: list[tuple[float, float] | None] = [None] * N
    for i in range(N):
        if hybrid and float(way[i].norm()) >= 0.1 and n_live[i] > 0:
            u = way[i] / way[i].norm()
            cmd, ref = (v_sum[i] / n_live[i]) @ u
            xdot[i] = (float(cmd), float(ref))
    return [(*(o if o is not None else (steps, [])), r, x) for o, r, x in zip(out, ratios, xdot, strict=True)]


def reference_pd_action(env, xdot: str = "zero") -> torch.Tensor:
    """The raw action of the reference-PD tracker at the env's current step: ``q_cmd = q_ref`` (of
    the step's observation, under either action base), ``u_ref`` and ``w`` actions 0, and
    ``xdot_cmd`` 0 or, with ``xdot="reference"``, the reference trunk's world velocity (linear,
    angular), under either ``xdot_base`` (the action is expressed in the base heading frame that
    ``process_actions`` rotates it from)."""
    from hybridmimic_rl.envs.actions import action_slices
    from hybridmimic_rl.envs.observations import ref_vel_w

    s, sl = env.scales, action_slices(env.variant)
    act = torch.zeros(env.num_envs, env.num_actions)
    base = env.ref.joint_pos if s.q_from_reference else s.q_offset
    act[:, sl["q_cmd"]] = (env.ref.joint_pos - base) / s.q_scale
    if xdot not in ("zero", "reference"):
        raise ValueError(f"xdot={xdot!r}: 'zero' or 'reference'")
    if "xdot_cmd" in sl and (xdot == "reference") != s.xdot_from_reference:  # the base is not the ask
        sign = 1.0 if xdot == "reference" else -1.0
        act[:, sl["xdot_cmd"]] = sign * xdot_action(env, ref_vel_w(env))
    return act


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--task", help="task id: the reference-PD tracker only")
    g.add_argument("--checkpoint", help="a policy checkpoint: its task, reference-PD and the policy")
    p.add_argument("--phases", default="0:10:0.5", help="start:stop:step (s)")
    p.add_argument("--steps", type=int, default=50, help="policy steps per episode (default 50)")
    p.add_argument("--xdot", choices=("zero", "reference"), default="zero",
                   help="hybrid variants: the reference-PD tracker's xdot_cmd (default zero)")  # fmt: skip
    a = p.parse_args(argv)
    import tasks
    from hybridmimic_rl.envs.actions import action_slices
    from hybridmimic_rl.envs.mimic_env import MimicEnv
    from hybridmimic_rl.eval.track import eval_env_cfg, set_eval_conditions
    from hybridmimic_rl.rl.policy import load_policy

    t0, t1, dt = (float(x) for x in a.phases.split(":"))
    phases = [t0 + i * dt for i in range(int(round((t1 - t0) / dt)))]
    if a.checkpoint:
        ckpt = torch.load(a.checkpoint, map_location="cpu", weights_only=False)
        cfg = eval_env_cfg(ckpt, len(phases), "cpu", "mjc", [])
    else:
        ckpt = None
        cfg, _ = tasks.get_cfgs(a.task)
        set_eval_conditions(cfg, len(phases), "cpu", "mjc")
    env = MimicEnv(cfg)
    s = env.scales
    from hybridmimic_rl.motion.library import load_motion
    from robots.t1 import constants as C

    q = torch.as_tensor(load_motion(cfg.command.motion).joint_pos, dtype=torch.float32)
    need = ((q - s.q_offset) / s.q_scale).abs().amax(0)  # |a| the clip needs from the default pose
    j = int(need.argmax())
    print(f"[probe] clip {cfg.command.motion!r}: from the default pose, q_cmd = q_ref needs |a| up to "
          f"{float(need[j]):.1f} ({C.JOINT_NAMES[j]}; s_q {float(s.q_scale.min()):.3f}-"
          f"{float(s.q_scale.max()):.3f} rad per unit)")  # fmt: skip

    def ref_pd(obs):
        return reference_pd_action(env, a.xdot)

    if a.xdot == "reference" and "xdot_cmd" not in action_slices(env.variant):
        p.error(f"--xdot reference: variant {env.variant!r} has no xdot_cmd action")
    rows = {f"reference-PD (xdot_cmd {a.xdot})": probe(env, ref_pd, phases, a.steps)}
    if ckpt is not None:
        policy, _ = load_policy(ckpt, device="cpu")
        rows[f"policy {ckpt['iter']}"] = probe(env, policy, phases, a.steps)
    for name, res in rows.items():
        full = sum(1 for n, *_ in res if n == a.steps)
        print(f"[probe] {name}: {full} of {len(res)} start phases last {a.steps} steps")
        for t, (n, why, r, x) in zip(phases, res, strict=True):
            travel = "" if r is None else f" | travel {r:+.2f} of the reference's"
            if x is not None:
                travel += f" | xdot_cmd along it {x[0]:+.3f} m/s (reference trunk {x[1]:+.3f})"
            print(f"  phase {t:6.2f} s: {n:4d} steps {' '.join(why)}{travel}")
    env.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
