"""``scripts/refpd_probe.py``'s reference-PD action: decoded by the env's own action processing it
commands the reference joints (under either joint action base) and, with ``xdot="reference"``,
the reference trunk's world velocity as ``xdot_cmd`` (rotated from the base heading frame), 0
otherwise, under either ``xdot_base``."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
import torch
from support import make_env, short_clip

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from hybridmimic_rl.envs.actions import process_actions  # noqa: E402
from scripts.refpd_probe import reference_pd_action  # noqa: E402

# (joint_pos_base, xdot_base)
BASES = [("reference", "zero"), ("default", "zero"), ("reference", "reference")]


@pytest.mark.parametrize(("base", "xdot_base"), BASES)
def test_reference_pd_action_commands_the_reference(base, xdot_base):
    env = make_env(short_clip(40), variant="hybrid", num_envs=2, actions__joint_pos_base=base,
                   actions__xdot_base=xdot_base)  # fmt: skip
    env.step(torch.zeros(2, env.num_actions))
    env.step(torch.zeros(2, env.num_actions))  # the turning clip has a heading and a velocity now
    quat = env.sim.body_quat_w[:, 0]
    ref = env.ref
    for xdot in ("zero", "reference"):
        a = reference_pd_action(env, xdot)
        xdot_ref = torch.cat([ref.body_lin_vel_w[:, 0], ref.body_ang_vel_w[:, 0]], -1)
        out = process_actions(a, "hybrid", env.scales, quat, ref.contact, (1.0, 0.0), ref.joint_pos, xdot_ref)
        torch.testing.assert_close(out["q_cmd"], ref.joint_pos, atol=1e-5, rtol=0)
        torch.testing.assert_close(out["u_ref"], torch.zeros_like(out["u_ref"]))
        want = torch.cat([ref.body_lin_vel_w[:, 0], ref.body_ang_vel_w[:, 0]], -1)
        if xdot == "zero":
            want = torch.zeros_like(want)
        else:
            assert float(want[:, :3].norm(dim=-1).min()) > 0.01  # a moving reference: not trivially 0
        torch.testing.assert_close(out["xdot_cmd"], want, atol=1e-5, rtol=0)
    with pytest.raises(ValueError, match="'up'"):
        reference_pd_action(env, "up")
