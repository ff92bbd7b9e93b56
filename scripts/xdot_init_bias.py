"""Did training move the ``xdot_cmd`` action backward, or was it there at initialisation?

A driver checkpoint (a trained policy) runs deterministically in its task's env (MuJoCo C on the
CPU, randomisation and observation noise off) from a few start phases; on the observations of
every step before the episode's first termination, each ``--actors`` checkpoint (e.g. the
untrained iteration-0 networks ``train.py`` starts from for several seeds, and the trained one)
is evaluated, its ``xdot_cmd`` action decoded to the world as the env does (heading frame of the
step's start, ``xdot_lin_scale``; the action's own part, without an ``xdot_base="reference"``
addition) and projected on the reference's horizontal travel direction. An untrained checkpoint
has an identity observation normaliser, so ``--normalizer-from`` (default: the driver) lends every
actor the observation statistics the driver's training gathered: ``Delta = trained - init`` on
the same inputs is what training changed. Prints and writes JSON: the mean (and the 10/90 %
quantiles over steps) of each actor's command along the travel, m/s.

    python scripts/xdot_init_bias.py --driver /tmp/ab_zero/T1-Jump-Hybrid/<run>/model_40.pt \
        --actors /tmp/xd/init/T1-Jump-Hybrid/*_s1/model_0.pt ... --out docs/results/xdot_sweep/init_bias.json

(the iteration-0 checkpoints: ``scripts/save_init_checkpoint.py``, FINDINGS.md gives the commands.)
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

NORMALIZER_KEYS = (
    "obs_normalizer._mean",
    "obs_normalizer._var",
    "obs_normalizer._std",
    "obs_normalizer.count",
)


def collect(env, policy, phases: list[float], steps: int) -> tuple[torch.Tensor, torch.Tensor]:
    """``(actor input (S, D), base quat (S, 4))`` of the live steps of a deterministic ``policy`` rollout
    (terminations evaluated every step, not resetting; an env stops at its first)."""
    from scripts.refpd_probe import fired_terminations, force_starts

    N = env.num_envs
    obs = force_starts(env, torch.tensor(phases), "collect")
    alive = torch.ones(N, dtype=torch.bool)
    got_obs, got_q = [], []
    for _ in range(steps):
        got_obs.append(torch.cat([obs[g] for g in policy.obs_groups], -1)[alive].clone())
        got_q.append(env.sim.qpos[alive, 3:7].clone())
        with torch.no_grad():
            a = policy(obs)
        obs, _, _, extras = env.step(a)
        ended = extras["time_outs"].bool()
        for t in fired_terminations(env).values():
            ended |= t.bool()
        alive &= ~ended
        if not bool(alive.any()):
            break
    return torch.cat(got_obs), torch.cat(got_q)


def xdot_along(
    ckpt: dict, obs: torch.Tensor, quat: torch.Tensor, scale: torch.Tensor, e: torch.Tensor
) -> torch.Tensor:
    """The actor's decoded world ``xdot_cmd`` (action part) along ``e``, one value per step."""
    from hybridmimic_rl.envs.actions import action_slices, heading_to_world
    from hybridmimic_rl.rl.policy import DeterministicActor, build_actor

    actor = DeterministicActor(build_actor(ckpt)).eval()
    with torch.no_grad():
        a = actor(obs)  # the actor groups concatenated, as Policy feeds it
    x = heading_to_world(scale * a[:, action_slices(ckpt["infos"]["variant"])["xdot_cmd"]], quat)
    return x[:, :3] @ e


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--driver", required=True, help="the trained checkpoint that drives the env")
    p.add_argument("--actors", nargs="+", required=True, help="checkpoints to evaluate on its observations")
    p.add_argument("--normalizer-from", help="observation normaliser for every actor (default: the driver's)")
    p.add_argument("--phases", default="0:9:1", help="start:stop:step (s), default 0:9:1")
    p.add_argument("--steps", type=int, default=100, help="policy steps per start phase (default 100)")
    p.add_argument("--out", help="write the JSON here")
    a = p.parse_args(argv)
    from hybridmimic_rl.envs.mimic_env import MimicEnv
    from hybridmimic_rl.eval.track import eval_env_cfg
    from hybridmimic_rl.rl.policy import load_policy
    from scripts.xdot_reward_sweep import parse_phases, travel_direction

    torch.set_num_threads(1)
    phases = parse_phases(a.phases)
    load = lambda f: torch.load(f, map_location="cpu", weights_only=False)  # noqa: E731
    driver = load(a.driver)
    cfg = eval_env_cfg(driver, len(phases), "cpu", "mjc", [])
    env = MimicEnv(cfg)
    policy, _ = load_policy(driver, device="cpu")
    obs, quat = collect(env, policy, phases, a.steps)
    scale, e = env.scales.xdot_scale, travel_direction(cfg.command.motion)
    env.close()
    norm = load(a.normalizer_from) if a.normalizer_from else driver
    print(f"[init-bias] driver {a.driver} (iteration {driver['iter']}): {obs.shape[0]} steps from "
          f"{len(phases)} phases; normaliser of {a.normalizer_from or a.driver}; "
          f"travel axis {e.tolist()}")  # fmt: skip
    rows = []
    for f in a.actors:
        ck = load(f)
        if ck["actor_state_dict"]["mlp.0.weight"].shape[1] != obs.shape[1]:
            raise SystemExit(
                f"{f}: actor input {ck['actor_state_dict']['mlp.0.weight'].shape[1]} != {obs.shape[1]}"
            )
        for k in NORMALIZER_KEYS:
            ck["actor_state_dict"][k] = norm["actor_state_dict"][k].clone()
        x = xdot_along(ck, obs, quat, scale, e)
        q = torch.quantile(x, torch.tensor([0.1, 0.9]))
        env_cfg = ck["infos"]["env_cfg"]
        rows.append({"checkpoint": f, "iter": int(ck["iter"]), "seed": int(env_cfg.get("seed", -1)),
                     "xdot_base": env_cfg["actions"]["xdot_base"], "mean": float(x.mean()),
                     "q10": float(q[0]), "q90": float(q[1])})  # fmt: skip
        r = rows[-1]
        print(f"  {f}: iteration {r['iter']}, seed {r['seed']}, xdot_base {r['xdot_base']}: "
              f"xdot_cmd action along the travel {r['mean']:+.3f} m/s "
              f"(10-90 % {r['q10']:+.3f} .. {r['q90']:+.3f})")  # fmt: skip
    if a.out:
        out = {"driver": a.driver, "normalizer_from": a.normalizer_from or a.driver, "phases": phases,
               "steps_collected": int(obs.shape[0]), "axis_world": e.tolist(), "actors": rows}  # fmt: skip
        Path(a.out).parent.mkdir(parents=True, exist_ok=True)
        Path(a.out).write_text(json.dumps(out, indent=1))
        print(f"[init-bias] wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
