"""Which reward term pays for a backward centroidal velocity command? An ``xdot_cmd`` offset sweep.

The task's env (MuJoCo C on the CPU, randomisation and observation noise off, terminations
evaluated every step but not resetting) is driven by a base actor plus a constant world-frame
``xdot_cmd`` offset ``v * e`` (linear rows only), ``e`` one of three axes: ``travel`` (the unit
vector of the reference anchor's horizontal start-to-end displacement over the whole clip),
``lateral`` (``z x travel``) or ``vertical`` (``+z``). Base actors: the reference-PD tracker of
``scripts/refpd_probe.py`` (``q_cmd = q_ref``, other actions 0; ``--xdot zero|reference`` its
``xdot_cmd`` before the offset) or, with ``--checkpoint``, a trained policy's deterministic
action. One env per (start phase, v). Per env, over the steps until its first termination (the
terminating step included, as training counts it): the mean per-step value of every reward term,
weighted as the env sums it (``weight * dt * term``, the values ``MimicEnv.reward_terms`` hands
to ``step``), their sum over the window (the return: it also pays for surviving), the steps
survived, and the mean along ``e`` of the commanded ``xdot_cmd``, of the realised trunk velocity,
of the reference trunk's velocity, of ``xddot_cmd`` and of ``xddot_sim``. Printed and written as
JSON: per v the means over the start phases, and per term the least-squares slope over v.
``--kick``: no ``xdot_cmd`` offset; the trunk's start velocity gets ``v * e`` instead (a one-off
push: the return's true dependence on the trunk velocity, to compare with a critic's dV/dv).

    python scripts/xdot_reward_sweep.py --axis travel --out docs/results/xdot_sweep/refpd_travel.json
    python scripts/xdot_reward_sweep.py --axis travel --steps 1 \
        --out docs/results/xdot_sweep/refpd_travel_1step.json
    python scripts/xdot_reward_sweep.py --checkpoint runs/jump_hybrid_ref/model_338.pt --axis travel
    python scripts/xdot_reward_sweep.py --checkpoint runs/jump_hybrid_ref/model_338.pt --kick --steps 100
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

AXES = ("travel", "lateral", "vertical")
SERIES = ("xdot_cmd", "trunk_vel", "ref_trunk_vel", "xddot_cmd", "xddot_sim")


def travel_direction(motion_name: str) -> torch.Tensor:
    """Unit world vector (3,) of the clip's anchor horizontal start-to-end displacement."""
    from hybridmimic_rl.motion.library import load_motion

    p = torch.as_tensor(load_motion(motion_name).body_pos_w[:, 0], dtype=torch.float32)
    d = p[-1] - p[0]
    d[2] = 0.0
    if float(d.norm()) < 0.05:
        raise ValueError(f"clip {motion_name!r}: the anchor travels {float(d.norm()):.3f} m, no direction")
    return d / d.norm()


def axis_vector(axis: str, travel: torch.Tensor) -> torch.Tensor:
    """The world unit vector of ``axis`` (one of ``AXES``)."""
    if axis == "travel":
        return travel
    if axis == "lateral":
        return torch.stack([-travel[1], travel[0], torch.zeros(())])
    if axis == "vertical":
        return torch.tensor([0.0, 0.0, 1.0])
    raise ValueError(f"axis {axis!r}: one of {AXES}")


def capture_reward_terms(env) -> tuple[dict[str, torch.Tensor], object]:
    """Wrap ``env.reward_terms`` (which ``env.step`` calls with its scale) so that each step's
    weighted per-term rewards are copied into the returned dict; also returns the original
    method, to put back as ``env.reward_terms = inner`` when done."""
    captured: dict[str, torch.Tensor] = {}
    inner = env.reward_terms

    def capture(scale: float = 1.0):
        total, terms = inner(scale)
        captured.update({k: t.detach().clone() for k, t in terms.items()})
        return total, terms

    env.reward_terms = capture
    return captured, inner


def parse_phases(text: str) -> list[float]:
    """``"start:stop:step"`` (s) -> the start phases from start to stop, both included."""
    t0, t1, dt = (float(x) for x in text.split(":"))
    return [round(t0 + i * dt, 6) for i in range(int(round((t1 - t0) / dt)) + 1)]


def sweep(
    env, act: Callable, phases: list[float], vs: list[float], e: torch.Tensor, steps: int, kick: bool = False
) -> list[dict]:
    """One row per env ``i`` (phase ``phases[i // len(vs)]``, offset ``vs[i % len(vs)]``), see the
    module docstring; ``act(obs) -> raw actions (N, A)`` is the base actor. ``kick``: no
    ``xdot_cmd`` offset; instead the trunk's start velocity gets ``v * e`` (a one-off push)."""
    from hybridmimic_rl.envs.actions import action_slices
    from scripts.refpd_probe import fired_terminations, force_starts, xdot_action

    N, V = env.num_envs, len(vs)
    if N != len(phases) * V:
        raise ValueError(f"sweep: {N} envs for {len(phases)} phases x {V} offsets")
    xs = action_slices(env.variant)["xdot_cmd"]
    v = torch.tensor(vs, dtype=torch.float32).repeat(len(phases))
    obs = force_starts(env, torch.tensor(phases).repeat_interleave(V), "sweep")
    if kick:
        qvel = env.sim.qvel.clone()
        qvel[:, :3] += v[:, None] * e
        env.sim.reset_masked(torch.ones(N, dtype=torch.bool), env.sim.qpos.clone(), qvel)
    captured, inner = capture_reward_terms(env)
    sums = {k: torch.zeros(N) for k in env.reward_names}
    ser = {k: torch.zeros(N) for k in SERIES}
    n_live, alive, fired_by = torch.zeros(N), torch.ones(N, dtype=torch.bool), [""] * N
    try:
        for _ in range(steps):
            with torch.no_grad():
                a = act(obs).clone()
                if not kick:
                    a[:, xs] += xdot_action(env, torch.cat([v[:, None] * e, torch.zeros(N, 3)], -1))
            obs, _, _, extras = env.step(a)
            live = alive.clone()  # this step counts for the envs alive before it
            c = env.controller
            now = {"xdot_cmd": c.cmd.xdot_cmd[:, :3], "trunk_vel": env.sim.body_lin_vel_w[:, 0],
                   "ref_trunk_vel": env.ref.body_lin_vel_w[:, 0], "xddot_cmd": c.out.xddot_cmd[:, :3],
                   "xddot_sim": env.xddot_sim[:, :3]}  # fmt: skip
            for k in SERIES:
                ser[k] += torch.where(live, now[k] @ e, torch.zeros(N))
            for k in sums:
                sums[k] += torch.where(live, captured[k], torch.zeros(N))
            n_live += live.float()
            terms = fired_terminations(env)
            ended = extras["time_outs"].bool()
            for t in terms.values():
                ended |= t.bool()
            for i in torch.nonzero(ended & alive).flatten().tolist():
                fired_by[i] = " ".join(n for n, t in terms.items() if bool(t[i])) or "time_out"
            alive &= ~ended
    finally:
        env.reward_terms = inner
    rows = []
    for i in range(N):
        n = max(float(n_live[i]), 1.0)
        rows.append({"phase": phases[i // V], "v": vs[i % V], "steps": int(n_live[i]),
                     "ended_by": fired_by[i], "mean": {k: float(s[i]) / n for k, s in sums.items()},
                     "sum": {k: float(s[i]) for k, s in sums.items()},
                     **{k: float(s[i]) / n for k, s in ser.items()}})  # fmt: skip
    return rows


def round_floats(x):
    """``x`` with every float to 7 significant digits (the env's float32 precision): small JSON."""
    if isinstance(x, float):
        return float(f"{x:.7g}")
    if isinstance(x, dict):
        return {k: round_floats(v) for k, v in x.items()}
    if isinstance(x, list):
        return [round_floats(v) for v in x]
    return x


def slope(x: list[float], y: list[float]) -> float:
    """Least-squares slope of ``y`` on ``x``."""
    xt, yt = torch.tensor(x, dtype=torch.float64), torch.tensor(y, dtype=torch.float64)
    xc = xt - xt.mean()
    return float((xc * (yt - yt.mean())).sum() / (xc * xc).sum())


def summarise(rows: list[dict], vs: list[float], names: tuple[str, ...]) -> dict:
    """Per v the means over start phases; per term the slopes (per m/s) of those means over v."""
    per_v = []
    for v in vs:
        r = [x for x in rows if x["v"] == v]
        mean = lambda f, r=r: sum(f(x) for x in r) / len(r)  # noqa: E731
        per_v.append({"v": v, "steps": mean(lambda x: x["steps"]),
                      "mean": {k: mean(lambda x, k=k: x["mean"][k]) for k in names},
                      "sum": {k: mean(lambda x, k=k: x["sum"][k]) for k in names},
                      **{k: mean(lambda x, k=k: x[k]) for k in SERIES}})  # fmt: skip
    for key in ("mean", "sum"):
        for p in per_v:
            p[key]["total"] = sum(p[key][k] for k in names)
    slopes = {
        key: {k: slope(vs, [p[key][k] for p in per_v]) for k in (*names, "total")} for key in ("mean", "sum")
    }
    slopes["series"] = {k: slope(vs, [p[k] for p in per_v]) for k in ("steps", *SERIES)}
    return {"per_v": per_v, "slope_per_mps": slopes}


def print_table(summary: dict, names: tuple[str, ...], key: str) -> None:
    cols = (*names, "total")
    print(f"[sweep] {key} per step (weighted, x1e3), by offset v (m/s):" if key == "mean"
          else f"[sweep] {key} over the window (weighted, x1e3):")  # fmt: skip
    print("  " + "term".ljust(20) + "".join(f"{p['v']:>+9.2f}" for p in summary["per_v"]) + "   slope/(m/s)")
    for k in cols:
        vals = "".join(f"{1e3 * p[key][k]:9.3f}" for p in summary["per_v"])
        print("  " + k.ljust(20) + vals + f"   {1e3 * summary['slope_per_mps'][key][k]:+.3f}")
    for k in ("steps", *SERIES):
        print("  " + k.ljust(20) + "".join(f"{p[k]:9.3f}" for p in summary["per_v"])
              + f"   {summary['slope_per_mps']['series'][k]:+.3f}")  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    g = p.add_mutually_exclusive_group()
    g.add_argument("--task", default="T1-Jump-Hybrid", help="task id (reference-PD base actor)")
    g.add_argument("--checkpoint", help="a policy checkpoint: its task, its deterministic action as the base")
    p.add_argument("--phases", default="0:9:1", help="start:stop:step (s), default 0:9:1")
    p.add_argument("--v", default="-0.3,-0.2,-0.1,0,0.1,0.2,0.3", help="offsets (m/s), comma separated")
    p.add_argument("--axis", choices=AXES, default="travel")
    p.add_argument("--steps", type=int, default=40, help="policy steps per env (default 40)")
    p.add_argument("--xdot", choices=("zero", "reference"), default="zero",
                   help="reference-PD base: its xdot_cmd before the offset (default zero)")  # fmt: skip
    p.add_argument("--kick", action="store_true",
                   help="no xdot_cmd offset: add v * axis to the trunk's start velocity")  # fmt: skip
    p.add_argument("--out", help="write the JSON here")
    a = p.parse_args(argv)
    import tasks
    from hybridmimic_rl.envs.mimic_env import MimicEnv
    from hybridmimic_rl.eval.track import eval_env_cfg, set_eval_conditions
    from scripts.refpd_probe import reference_pd_action

    torch.set_num_threads(1)
    phases = parse_phases(a.phases)
    vs = [float(x) for x in a.v.split(",")]
    n = len(phases) * len(vs)
    if a.checkpoint:
        from hybridmimic_rl.rl.policy import load_policy

        ckpt = torch.load(a.checkpoint, map_location="cpu", weights_only=False)
        cfg = eval_env_cfg(ckpt, n, "cpu", "mjc", [])
    else:
        cfg, _ = tasks.get_cfgs(a.task)
        set_eval_conditions(cfg, n, "cpu", "mjc")
    if not cfg.is_hybrid:
        p.error(f"variant {cfg.variant!r} has no xdot_cmd action")
    env = MimicEnv(cfg)
    if a.checkpoint:
        policy, _ = load_policy(ckpt, device="cpu")
        act, base = policy, f"policy {ckpt['iter']} ({a.checkpoint})"
    else:
        act, base = (lambda obs: reference_pd_action(env, a.xdot)), f"reference-PD, xdot_cmd {a.xdot}"
    e = axis_vector(a.axis, travel_direction(cfg.command.motion))
    print(f"[sweep] {cfg.command.motion!r} ({cfg.variant}, xdot_base {cfg.actions.xdot_base}), "
          f"base {base}; axis {a.axis} = {e.tolist()}; {len(phases)} phases x {len(vs)} offsets, "
          f"{a.steps} steps")  # fmt: skip
    rows = sweep(env, act, phases, vs, e, a.steps, kick=a.kick)
    env.close()
    summary = summarise(rows, vs, env.reward_names)
    print_table(summary, env.reward_names, "mean")
    print_table(summary, env.reward_names, "sum")
    if a.out:
        out = {"motion": cfg.command.motion, "variant": cfg.variant, "xdot_base": cfg.actions.xdot_base,
               "base_actor": base, "mode": "kick" if a.kick else "xdot_cmd offset",
               "axis": a.axis, "axis_world": e.tolist(), "phases": phases, "v": vs,
               "steps": a.steps, "dt": env.dt, "units": "weighted reward per policy step (weight*dt*term); "
               "velocities m/s, accelerations m/s^2 along the axis", **summary, "rows": rows}  # fmt: skip
        Path(a.out).parent.mkdir(parents=True, exist_ok=True)
        Path(a.out).write_text(json.dumps(round_floats(out), separators=(",", ":")))
        print(f"[sweep] wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
