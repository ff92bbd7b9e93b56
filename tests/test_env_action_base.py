"""The base of the joint-position action (``ActionsCfg.joint_pos_base``): ``"reference"`` (the
default) gives ``q_cmd = q_ref + s_q a`` with the reference joints of the observation's step;
``"default"`` gives BeyondMimic's ``q_cmd = q_default + s_q a``. Checked by hand-made values, on the
env's commanded targets, in the deploy loop's decoding and the export metadata, and on checkpoints
written before the field existed (trained with the default pose: restored so)."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import torch
from support import make_env, short_clip

from hybridmimic_rl.envs import actions as A
from hybridmimic_rl.envs.config import MimicEnvCfg
from hybridmimic_rl.eval.deploy_io import decode_action
from hybridmimic_rl.rl.export import _action_meta
from robots.t1 import constants as C

n = C.NUM_JOINTS


def scales(base: str, variant: str = "beyondmimic") -> A.ActionScales:
    cfg = MimicEnvCfg(variant=variant)
    cfg.actions.joint_pos_base = base
    return A.ActionScales.from_cfg(cfg, torch.device("cpu"))


def yaw(angle: float) -> torch.Tensor:
    return torch.tensor([[math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)]])


def test_reference_base_hand_made():
    q_ref = torch.linspace(-1.0, 1.0, n).view(1, n)
    a = torch.zeros(1, n)
    a[0, 5] = 2.0
    out = A.process_actions(a, "beyondmimic", scales("reference"), yaw(0.0), None, (1.0, 0.0), q_ref)
    want = q_ref[0].clone()
    want[5] += 2.0 * C.ACTION_SCALE_BEYONDMIMIC[5]
    torch.testing.assert_close(out["q_cmd"][0], want)
    # the default base ignores q_ref
    out = A.process_actions(a, "beyondmimic", scales("default"), yaw(0.0), None, (1.0, 0.0), q_ref)
    want = torch.tensor(C.DEFAULT_JOINT_POS, dtype=torch.float32)
    want[5] += 2.0 * C.ACTION_SCALE_BEYONDMIMIC[5]
    torch.testing.assert_close(out["q_cmd"][0], want)
    with pytest.raises(ValueError, match="q_ref"):
        A.process_actions(a, "beyondmimic", scales("reference"), yaw(0.0), None, (1.0, 0.0))


def test_config_rejects_an_unknown_base():
    cfg = MimicEnvCfg()
    cfg.actions.joint_pos_base = "zero"
    with pytest.raises(ValueError, match="joint_pos_base.*'zero'"):
        cfg.validate()


@pytest.mark.parametrize("variant", ["beyondmimic", "hybrid"])
def test_env_commands_the_observed_reference_at_a_zero_action(variant):
    """A zero action commands the joints of the reference the policy observed (the step's start),
    not those of the phase after the step; with the default base, the default pose."""
    clip = short_clip(40)
    env = make_env(clip, variant=variant, num_envs=2, actions__joint_pos_base="reference")
    env.step(torch.zeros(2, env.num_actions))  # move off the first frame
    observed = env.ref.joint_pos.clone()
    env.step(torch.zeros(2, env.num_actions))
    torch.testing.assert_close(env.controller.cmd.q_cmd, observed)
    assert not torch.allclose(env.ref.joint_pos, observed)  # the reference moved during the step
    base = make_env(clip, variant=variant, num_envs=2, actions__joint_pos_base="default")
    base.step(torch.zeros(2, base.num_actions))
    want = torch.tensor(C.DEFAULT_JOINT_POS, dtype=torch.float32).expand(2, n)
    torch.testing.assert_close(base.controller.cmd.q_cmd, want)
    assert env.layout()["actions"]["q_cmd"]["base"] == "reference"
    assert MimicEnvCfg().actions.joint_pos_base == "reference"  # the default, every variant


def test_deploy_decoding_follows_the_metadata_base():
    layout = [["q_cmd", n], ["u_ref", n], ["w", 2], ["xdot_cmd", 6]]
    act_cfg = {"joint_pos_base": "reference", "u_ref_scale": 0.2}
    act_cfg.update(xdot_lin_scale=0.5, xdot_ang_scale=0.5)
    meta = {
        "action": _action_meta(act_cfg, layout),
        "default_joint_pos": C.DEFAULT_JOINT_POS.tolist(),
        "torque_limit": C.TORQUE_LIMIT.tolist(),
        "controller": {"fcs_w_contact": 1.0, "fcs_w_swing": 0.0},
    }
    assert meta["action"]["joint_pos_base"] == "reference"
    a = torch.randn(1, 54, generator=torch.Generator().manual_seed(1))
    q_ref = torch.randn(1, n, generator=torch.Generator().manual_seed(2))
    contact = torch.tensor([[1.0, 0.0]])
    want = A.process_actions(a, "hybrid", scales("reference", "hybrid"), yaw(0.7), contact, (1.0, 0.0), q_ref)
    got = decode_action(meta, a[0].double().numpy(), yaw(0.7)[0].double().numpy(), contact[0].numpy(),
                        q_ref[0].double().numpy())  # fmt: skip
    np.testing.assert_allclose(got["q_cmd"], want["q_cmd"][0].double().numpy(), atol=1e-5)
    with pytest.raises(ValueError, match="pass the reference joints"):
        decode_action(meta, a[0].numpy(), yaw(0.7)[0].numpy(), contact[0].numpy())
    meta["action"]["joint_pos_base"] = "mean"
    with pytest.raises(ValueError, match="'mean'"):
        decode_action(meta, a[0].numpy(), yaw(0.7)[0].numpy(), contact[0].numpy(), q_ref[0].numpy())
    # a checkpoint from before the option has no joint_pos_base: BeyondMimic's default base
    assert _action_meta({}, layout)["joint_pos_base"] == "default"


def test_a_checkpoint_from_before_the_field_restores_the_default_base(tiny_checkpoint):
    """A checkpoint whose env config has no ``actions.joint_pos_base`` (written before the field
    existed, trained from the default pose) plays, evaluates and exports with ``"default"``; one that
    has it keeps its own."""
    from hybridmimic_rl.eval.track import eval_env_cfg
    from hybridmimic_rl.rl.checkpoint import load_checkpoint
    from hybridmimic_rl.rl.export import deploy_metadata
    from hybridmimic_rl.rl.policy import policy_env_cfg, stored_env_cfg

    ckpt = load_checkpoint(tiny_checkpoint)
    assert ckpt["infos"]["env_cfg"]["actions"]["joint_pos_base"] == "reference"
    assert policy_env_cfg(ckpt)[1].actions.joint_pos_base == "reference"
    assert eval_env_cfg(ckpt, 2, "cpu", "mjc", []).actions.joint_pos_base == "reference"
    old = copy.deepcopy(ckpt)
    del old["infos"]["env_cfg"]["actions"]["joint_pos_base"]
    del old["infos"]["env_cfg"]["actions"]["xdot_base"]
    assert stored_env_cfg(old["infos"])["actions"]["joint_pos_base"] == "default"
    assert stored_env_cfg(old["infos"])["actions"]["xdot_base"] == "zero"
    assert "joint_pos_base" not in old["infos"]["env_cfg"]["actions"]  # a copy: the checkpoint as read
    assert policy_env_cfg(old)[1].actions.joint_pos_base == "default"
    assert eval_env_cfg(old, 2, "cpu", "mjc", []).actions.joint_pos_base == "default"
    assert deploy_metadata(old)["action"]["joint_pos_base"] == "default"
    assert deploy_metadata(ckpt)["action"]["joint_pos_base"] == "reference"


def test_xdot_reference_base_hand_made():
    """``xdot_base="reference"`` adds the reference trunk's world ``[v; omega]`` to the heading-frame
    command rotated to the world; ``"zero"`` ignores it; a missing one is an error."""
    cfg = MimicEnvCfg(variant="hybrid")
    cfg.actions.xdot_base = "reference"
    s = A.ActionScales.from_cfg(cfg, torch.device("cpu"))
    a = torch.zeros(1, A.action_dim("hybrid"))
    a[0, A.action_slices("hybrid")["xdot_cmd"]] = torch.tensor([2.0, 0.0, 0.0, 0.0, 0.0, 1.0])
    xdot_ref = torch.tensor([[0.3, -0.1, 0.05, 0.0, 0.2, -0.4]])
    q_ref = torch.zeros(1, n)
    out = A.process_actions(a, "hybrid", s, yaw(math.pi / 2), None, (1.0, 0.0), q_ref, xdot_ref)
    # (1 m/s, 0, 0) heading-frame at +90 deg yaw -> (0, 1, 0) world; 0.5 rad/s about z stays on z
    torch.testing.assert_close(out["xdot_cmd"], xdot_ref + torch.tensor([[0.0, 1.0, 0.0, 0.0, 0.0, 0.5]]),
                               atol=1e-6, rtol=0)  # fmt: skip
    s0 = scales("reference", "hybrid")
    out0 = A.process_actions(a, "hybrid", s0, yaw(math.pi / 2), None, (1.0, 0.0), q_ref, xdot_ref)
    want0 = torch.tensor([[0.0, 1.0, 0.0, 0.0, 0.0, 0.5]])
    torch.testing.assert_close(out0["xdot_cmd"], want0, atol=1e-6, rtol=0)
    with pytest.raises(ValueError, match="xdot_ref"):
        A.process_actions(a, "hybrid", s, yaw(0.0), None, (1.0, 0.0), q_ref)
    cfg.actions.xdot_base = "ref"
    with pytest.raises(ValueError, match="xdot_base.*'ref'"):
        cfg.validate()


def test_env_commands_the_observed_reference_velocity_at_a_zero_action():
    """With ``xdot_base="reference"`` a zero action commands the reference trunk velocity the policy
    observed; the deploy loop's decoding of the same action agrees."""
    clip = short_clip(40)
    env = make_env(clip, variant="hybrid", num_envs=2, actions__xdot_base="reference")
    env.step(torch.zeros(2, env.num_actions))
    observed = torch.cat([env.ref.body_lin_vel_w[:, 0], env.ref.body_ang_vel_w[:, 0]], -1)
    assert float(observed[:, :3].norm(dim=-1).min()) > 0.01  # the clip walks: not trivially zero
    quat = env.sim.qpos[:, 3:7].clone()
    env.step(torch.zeros(2, env.num_actions))
    torch.testing.assert_close(env.controller.cmd.xdot_cmd, observed)
    act_cfg = {"xdot_base": "reference", "u_ref_scale": 0.2, "xdot_lin_scale": 0.5, "xdot_ang_scale": 0.5}
    layout = [["q_cmd", n], ["u_ref", n], ["w", 2], ["xdot_cmd", 6]]
    meta = {"action": _action_meta(act_cfg, layout), "default_joint_pos": C.DEFAULT_JOINT_POS.tolist(),
            "torque_limit": C.TORQUE_LIMIT.tolist(), "controller": {}}  # fmt: skip
    a = torch.randn(1, 54, generator=torch.Generator().manual_seed(3))
    want = A.process_actions(a, "hybrid", env.scales, quat[:1], None, (1.0, 0.0), env.ref.joint_pos[:1],
                             observed[:1])  # fmt: skip
    got = decode_action(meta, a[0].double().numpy(), quat[0].double().numpy(), np.zeros(2),
                        np.zeros(n), observed[0].double().numpy())  # fmt: skip
    np.testing.assert_allclose(got["xdot_cmd"], want["xdot_cmd"][0].double().numpy(), atol=1e-5)
    with pytest.raises(ValueError, match="pass the reference trunk velocity"):
        decode_action(meta, a[0].numpy(), quat[0].numpy(), np.zeros(2), np.zeros(n))
    assert _action_meta({}, layout)["xdot_base"] == "zero"  # the default, and every older checkpoint's
