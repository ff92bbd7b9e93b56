"""Which way does the policy-gradient signal push the ``xdot_cmd`` action along the travel?

A checkpoint's stochastic policy (its Gaussian, the trained std) runs in its task's env on the
CPU (MuJoCo C) under the training conditions (randomisation, pushes, observation noise,
terminations that reset, the checkpoint's adaptive start sampler; ``--eval-conditions``: all
off) for ``--steps`` steps. Per step, the exploration noise of the ``xdot_cmd`` action is decoded
to the world as the env does (heading frame, ``xdot_lin_scale``) and projected on the reference's
horizontal travel: ``eps`` (m/s). Its regression slope ``Cov(eps, X) / Var(eps)`` estimates
``dE[X] / d mu`` (the score-function gradient of the mean command along the travel) for:

* ``A``: PPO's GAE advantage (gamma, lambda of the checkpoint's agent config) with the
  checkpoint's critic: the signal PPO's actor loss follows; split into the lambda-return of the
  actual rewards (per term and total) and the rest, the critic's bootstrap part;
* per reward term ``k``: the discounted ``--horizon``-step return of that term (weighted as the
  env sums it, stopped at the episode's end), and its sum; ``--horizon 1``: the step's own reward.

Standard errors from the spread of the per-env means (envs are independent). Positive: the signal
pushes the command forward along the travel. Also the critic's mean dV/d(input) over the visited
states for the trunk's forward velocity and the anchor / reference x positions, and (``observed``,
:func:`observed_slopes`) how the coming return and falls go with the trunk's velocity beyond the
reference's over the visited states, the correlation such a critic learns. Prints and writes
JSON.

    python scripts/xdot_pg_signal.py --checkpoint /tmp/ab_zero/T1-Jump-Hybrid/<run>/model_40.pt \
        --out docs/results/xdot_sweep/pg_cpu40_zero.json
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def build_critic(ckpt: dict) -> torch.nn.Module:
    """``critic obs -> V`` (normaliser and MLP) of a checkpoint."""
    from rsl_rl.utils import resolve_class
    from tensordict import TensorDict

    cfg, sd = ckpt["infos"]["agent_cfg"], ckpt["critic_state_dict"]
    obs = TensorDict({"critic_obs": torch.zeros(1, int(sd["mlp.0.weight"].shape[1]))}, batch_size=[1])
    cls, ccfg = resolve_class(cfg["critic"])
    critic = cls(obs, {"critic": ["critic_obs"]}, "critic", 1, **ccfg)
    critic.load_state_dict(sd, strict=True)
    critic.eval()
    return lambda x: critic.mlp(critic.obs_normalizer(x)).squeeze(-1)


def env_frame_slices(cfg) -> dict[str, tuple[int, int]]:
    """``{name: (offset in one critic frame, frame size)}`` of the critic inputs probed below."""
    from hybridmimic_rl.envs.terms import obs_dim, obs_slices

    oc = cfg.observations
    n_pol, frame = obs_dim(oc.policy), obs_dim(oc.policy) + obs_dim(oc.critic)
    pol, cri = obs_slices(oc.policy), obs_slices(oc.critic)
    return {"base_lin_vel_b_x": (pol["base_lin_vel_b"].start, frame), "p_x": (n_pol + cri["p"].start, frame),
            "p_ref_x": (n_pol + cri["p_ref"].start, frame)}  # fmt: skip


def critic_gradient(critic, obs: torch.Tensor, at: dict[str, tuple[int, int]]) -> dict[str, float]:
    """Mean over ``obs (S, D)`` of dV/d(input), each input summed over the stacked frames (a shift
    of it in every frame; the velocity also in the newest frame alone); ``p_x + p_ref_x``: both
    shifted together (a position along x that leaves the tracking error unchanged)."""
    x = obs.clone().requires_grad_(True)
    with torch.enable_grad():
        critic(x).sum().backward()
    g = x.grad
    out = {k: float(g[:, off::frame].sum(-1).mean()) for k, (off, frame) in at.items()}
    out["p_x + p_ref_x"] = out["p_x"] + out["p_ref_x"]
    off, frame = at["base_lin_vel_b_x"]
    out["base_lin_vel_b_x (newest frame)"] = float(g[:, g.shape[1] - frame + off].mean())
    return out


def slope_and_se(eps: torch.Tensor, x: torch.Tensor, valid: torch.Tensor) -> tuple[float, float]:
    """``Cov(eps, x) / Var(eps)`` over the valid (T, N) entries and its standard error from the
    spread of the N per-env means of ``eps (x - mean x)``."""
    e, v = eps.double(), valid.double()
    n = v.sum()
    xm = (x.double() * v).sum() / n
    var = (e * e * v).sum() / n
    prod = e * (x.double() - xm) * v
    per_env = prod.sum(0) / v.sum(0).clamp(min=1)
    N = per_env.numel()
    return float(prod.sum() / n / var), float(per_env.std() / math.sqrt(N) / var)


def h_step_return(r: torch.Tensor, dones: torch.Tensor, gamma: float, h: int) -> torch.Tensor:
    """Per step of ``r (T, N)`` the discounted return of the next ``h`` steps (its own included),
    stopped after the first episode end in ``dones (T, N)`` (that step's reward counts) and at the
    rollout's end."""
    T = r.shape[0]
    disc = gamma ** torch.arange(h, dtype=torch.float32)
    G, alive = torch.zeros_like(r), torch.ones_like(r)
    for k in range(h):
        idx = torch.arange(T) + k
        ok = idx < T
        G[ok] += disc[k] * alive[ok] * r[idx[ok]]
        alive[ok] *= (~dones[idx[ok]]).float()
    return G


def observed_slopes(
    v_dev: torch.Tensor,
    r: torch.Tensor,
    dones: torch.Tensor,
    falls: torch.Tensor,
    valid: torch.Tensor,
    gamma: float,
    h: int,
) -> dict:
    """What a critic fit to the visited states sees: the regression slopes, over the valid (T, N)
    steps, of the discounted ``h``-step return of ``r`` (stopped at the episode's end) and of "a
    fall (a termination that is not a time-out) within ``h`` steps" on ``v_dev`` (m/s), the
    trunk's velocity along the travel beyond the reference's. Unlike the exploration-noise slopes
    these are correlations of the states, not effects of the command."""
    G = h_step_return(r, dones, gamma, h)
    # a fall ends its episode, so at most one comes before the return stops: the undiscounted
    # h-step "return" of the fall indicator is 1 if one comes within h steps, else 0
    fall = h_step_return(falls.float(), dones, 1.0, h)
    vc = v_dev - v_dev[valid].mean()
    return {
        "return": dict(zip(("slope", "se"), slope_and_se(vc, G, valid), strict=True)),
        "fall": dict(zip(("slope", "se"), slope_and_se(vc, fall, valid), strict=True)),
        "fall_rate": float(fall[valid].mean()),
        "v_dev_std": float(v_dev[valid].std()),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--checkpoint", required=True)
    p.add_argument("--num-envs", type=int, default=64)
    p.add_argument("--steps", type=int, default=250, help="rollout steps (default 250)")
    p.add_argument("--horizon", type=int, default=50, help="per-term return horizon (default 50)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--eval-conditions", action="store_true", help="randomisation, noise, adaptive sampling off"
    )
    p.add_argument("--out", help="write the JSON here")
    a = p.parse_args(argv)
    from hybridmimic_rl.envs.actions import action_slices, heading_to_world
    from hybridmimic_rl.envs.mimic_env import MimicEnv
    from hybridmimic_rl.eval.track import eval_env_cfg
    from hybridmimic_rl.rl.policy import DeterministicActor, build_actor
    from scripts.xdot_reward_sweep import capture_reward_terms, travel_direction

    torch.set_num_threads(1)
    torch.manual_seed(a.seed)
    ckpt = torch.load(a.checkpoint, map_location="cpu", weights_only=False)
    cfg = eval_env_cfg(ckpt, a.num_envs, "cpu", "mjc", [])
    cfg.seed = a.seed
    if not a.eval_conditions:  # back to the training conditions
        cfg.events.enabled, cfg.observations.noise = True, True
        cfg.command.adaptive = bool(ckpt["infos"]["env_cfg"]["command"]["adaptive"])
    env = MimicEnv(cfg)
    if not a.eval_conditions and "env_state" in ckpt:
        env.load_state_dict(ckpt["env_state"])
    actor = DeterministicActor(build_actor(ckpt)).eval()
    std = ckpt["actor_state_dict"]["distribution.std_param"].float()
    critic = build_critic(ckpt)
    alg = ckpt["infos"]["agent_cfg"]["algorithm"]
    gamma, lam = float(alg["gamma"]), float(alg["lam"])
    groups = ckpt["infos"]["agent_cfg"]["obs_groups"]
    xs = action_slices(env.variant)["xdot_cmd"]
    scale, e = env.scales.xdot_scale, travel_direction(cfg.command.motion)

    captured, inner = capture_reward_terms(env)
    T, N, names = a.steps, env.num_envs, env.reward_names
    eps, mu_al = torch.zeros(T, N), torch.zeros(T, N)
    rew, dones = torch.zeros(len(names), T, N), torch.zeros(T, N, dtype=torch.bool)
    r_env, values = torch.zeros(T, N), torch.zeros(T + 1, N)
    time_outs, critic_obs = torch.zeros(T, N, dtype=torch.bool), []
    v_dev = torch.zeros(T, N)  # the trunk's world velocity along the travel minus the reference's
    obs = env.get_observations()
    cat = lambda o, g: torch.cat([o[k] for k in groups[g]], -1)  # noqa: E731
    with torch.no_grad():
        for t in range(T):
            mu = actor(cat(obs, "actor"))
            values[t] = critic(cat(obs, "critic"))
            noise = torch.randn_like(mu) * std
            q = env.sim.qpos[:, 3:7]
            to_al = lambda x, q=q: heading_to_world(scale * x[:, xs], q)[:, :3] @ e  # noqa: E731
            eps[t], mu_al[t] = to_al(noise), to_al(mu)
            v_dev[t] = (env.sim.qvel[:, :3].float() - env.ref.body_lin_vel_w[:, 0].float()) @ e
            obs, r, d, extras = env.step(mu + noise)
            r_env[t], dones[t] = r, d.bool()
            time_outs[t] = extras["time_outs"].bool()
            critic_obs.append(cat(obs, "critic").clone())
            rew[:, t] = torch.stack([captured[k] for k in names])
        values[T] = critic(cat(obs, "critic"))
    env.reward_terms = inner
    env.close()
    # GAE as rsl-rl computes it (a time-out's reward bootstraps with the step's V(s_t)), and its
    # parts: per term the lambda-return of the actual rewards, the rest the critic's (bootstrap)
    r_env = r_env + gamma * values[:T] * time_outs.float()
    adv, last = torch.zeros(T, N), torch.zeros(N)
    lam_ret, last_k = torch.zeros(len(names), T, N), torch.zeros(len(names), N)
    for t in reversed(range(T)):
        nd = (~dones[t]).float()
        delta = r_env[t] + gamma * values[t + 1] * nd - values[t]
        last = delta + gamma * lam * nd * last
        adv[t] = last
        last_k = rew[:, t] + gamma * lam * nd * last_k
        lam_ret[:, t] = last_k
    valid = torch.zeros(T, N, dtype=torch.bool)
    valid[: T - max(a.horizon, 60)] = True  # every return / advantage of these steps is complete enough
    out = {"checkpoint": a.checkpoint, "conditions": "eval" if a.eval_conditions
           else "training", "num_envs": N, "steps": T, "horizon": a.horizon, "seed": a.seed, "gamma": gamma,
           "lam": lam, "axis_world": e.tolist(), "mean_command_along_travel": float(mu_al[valid].mean()),
           "noise_std_along_travel": float(eps[valid].std()), "episode_ends": int(dones.sum())}  # fmt: skip
    b, se = slope_and_se(eps, adv, valid)
    out["gae_advantage"] = {"slope": b, "se": se}
    out["gae_reward_part"] = {
        name: dict(zip(("slope", "se"), slope_and_se(eps, x, valid), strict=True))
        for name, x in (*zip(names, lam_ret, strict=True), ("total", lam_ret.sum(0)))
    }
    out["gae_critic_part"] = dict(
        zip(("slope", "se"), slope_and_se(eps, adv - lam_ret.sum(0), valid), strict=True)
    )
    out["critic_gradient"] = critic_gradient(critic, torch.cat(critic_obs), env_frame_slices(cfg))
    terms = {}
    for h in sorted({1, a.horizon}):
        for k, name in enumerate((*names, "total")):
            r = rew.sum(0) if name == "total" else rew[k]
            fit = slope_and_se(eps, h_step_return(r, dones, gamma, h), valid)
            terms.setdefault(f"horizon_{h}", {})[name] = {"slope": fit[0], "se": fit[1]}
    out["terms"] = terms
    out["observed"] = observed_slopes(v_dev, rew.sum(0), dones, dones & ~time_outs, valid, gamma, a.horizon)
    print(f"[pg] {a.checkpoint} ({out['conditions']} conditions, seed {a.seed}): {N} envs x {T} steps, "
          f"{out['episode_ends']} episode ends; mean command along the travel "
          f"{out['mean_command_along_travel']:+.3f} m/s, exploration std along it "
          f"{out['noise_std_along_travel']:.3f} m/s")  # fmt: skip
    print(
        f"  dE[A_GAE]/dmu: {b:+.4f} +- {se:.4f} (per m/s); of it the rewards' lambda-return "
        f"{out['gae_reward_part']['total']['slope']:+.4f} +- {out['gae_reward_part']['total']['se']:.4f}, "
        f"the critic's part {out['gae_critic_part']['slope']:+.4f} +- {out['gae_critic_part']['se']:.4f}"
    )
    print("  critic dV/dx (mean over the visited states): " + ", ".join(
        f"{k} {v:+.4f}" for k, v in out["critic_gradient"].items()))  # fmt: skip
    hs = sorted({1, a.horizon})
    print("  term".ljust(22) + "".join(f"{'h=' + str(h) + ' slope +- se':>26}" for h in hs)
          + f"{'GAE lambda-return +- se':>28}")  # fmt: skip
    for name in (*names, "total"):
        cells = [terms[f"horizon_{h}"][name] for h in hs] + [out["gae_reward_part"][name]]
        print("  " + name.ljust(20) + "".join(f"{c['slope']:+15.4f} +- {c['se']:.4f}" for c in cells))
    o = out["observed"]
    print(
        f"  observed over the visited states, per m/s of the trunk's velocity along the travel "
        f"beyond the reference's: {a.horizon}-step return {o['return']['slope']:+.4f} +- "
        f"{o['return']['se']:.4f}, fall within {a.horizon} steps {o['fall']['slope']:+.4f} +- "
        f"{o['fall']['se']:.4f} (fall rate {o['fall_rate']:.3f}; velocity std {o['v_dev_std']:.3f})"
    )
    if a.out:
        Path(a.out).parent.mkdir(parents=True, exist_ok=True)
        Path(a.out).write_text(json.dumps(out, indent=1))
        print(f"[pg] wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
