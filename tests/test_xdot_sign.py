"""The sign chain of the centroidal velocity command, end to end: a positive ``xdot_cmd`` action
along +x of the base heading frame must become a positive world-x ``xdot_cmd``, a positive
``xddot_cmd = K_vel (xdot_cmd - xdot)`` (eq. 10), a positive summed ground-reaction force
``sum_i F*_i,x = m xddot_cmd,x`` (eq. 8's linear rows) and, in MuJoCo, a larger forward CoM
acceleration than the opposite command. The existing tests cover eq. 8 on random cases and the
heading rotation at +90 deg yaw; these check the direction of the whole chain against hand
computed numbers on the standing T1 and on the env.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import torch
from support import P, make_env, mjc_case, run, short_clip

from hybridmimic_rl.envs import actions as A
from hybridmimic_rl.envs.config import MimicEnvCfg
from robots.t1.constants import GRAVITY, NUM_JOINTS, T1_XML


def zquat(yaw: float) -> torch.Tensor:
    return torch.tensor([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


def test_positive_action_along_heading_is_positive_world_command():
    s = A.ActionScales.from_cfg(MimicEnvCfg(variant="hybrid"), torch.device("cpu"))
    a = torch.zeros(2, A.action_dim("hybrid"))
    a[:, A.action_slices("hybrid")["xdot_cmd"].start] = 0.4  # +x of the heading frame, 0.4 * 0.5 m/s
    quat = torch.stack([zquat(0.0), zquat(math.pi)])  # facing +x, facing -x
    out = A.process_actions(a, "hybrid", s, quat, torch.ones(2, 2), (1.0, 0.0), torch.zeros(2, NUM_JOINTS))
    np.testing.assert_allclose(
        out["xdot_cmd"].numpy(), [[0.2, 0, 0, 0, 0, 0], [-0.2, 0, 0, 0, 0, 0]], atol=1e-6
    )


def test_positive_xdot_cmd_gives_positive_x_force_standing():
    model = mujoco.MjModel.from_xml_path(str(T1_XML))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    case = {k: np.asarray(v)[None] for k, v in mjc_case(model, data).items()}
    m = float(case["m"][0])
    for v in (0.2, -0.2):
        xdot_cmd = np.array([[v, 0.0, 0.0, 0.0, 0.0, 0.0]])
        out = run(dict(case, xdot=np.zeros((1, 6)), xdot_cmd=xdot_cmd, u_ref=np.zeros((1, NUM_JOINTS)),
                       w=np.zeros((1, 2))), torch.float64)  # fmt: skip
        # hand: xddot_cmd,x = K_vel_lin (v - 0) = 5 v; sum F_x = m 5 v; sum F_z = m g
        assert P.K_vel_lin == 5.0
        np.testing.assert_allclose(out.xddot_cmd[0].numpy(), [5.0 * v, 0, 0, 0, 0, 0], atol=1e-12)
        F = out.F_star[0].numpy()
        np.testing.assert_allclose(F[:, 0].sum(), m * 5.0 * v, rtol=1e-9)
        np.testing.assert_allclose(F[:, 2].sum(), m * GRAVITY, rtol=1e-9)
        assert np.sign(F[:, 0].sum()) == np.sign(v)


def test_env_forward_command_accelerates_forward():
    """Two identical envs (randomisation off, same start): +0.3 vs -0.3 m/s along world x for one
    policy step, the joints on the reference: the + env's controller asks for a positive x force
    and its CoM gains more x velocity than the - env's."""
    env = make_env(short_clip(40), variant="hybrid", num_envs=2, events__enabled=False,
                   observations__noise=False, command__fixed_start_phase=0.0)  # fmt: skip
    assert float(env.sim.qpos[0, 3:7].sub(env.sim.qpos[1, 3:7]).abs().max()) == 0.0
    yaw = float(2 * math.atan2(env.sim.qpos[0, 6], env.sim.qpos[0, 3]))
    sl, s = A.action_slices("hybrid"), env.scales
    a = torch.zeros(2, env.num_actions)
    base = env.ref_joint_pos if s.q_from_reference else s.q_offset
    a[:, sl["q_cmd"]] = (env.ref_joint_pos - base) / s.q_scale  # q_cmd = q_ref under either base
    x = torch.tensor([[0.3, 0.0, 0.0], [-0.3, 0.0, 0.0]])  # world
    rot = torch.tensor(
        [[math.cos(yaw), math.sin(yaw), 0.0], [-math.sin(yaw), math.cos(yaw), 0.0], [0, 0, 1.0]]
    )
    a[:, sl["xdot_cmd"].start : sl["xdot_cmd"].start + 3] = (x @ rot.T) / s.xdot_scale[:3]  # world -> heading
    v0 = env.sim.com_vel[:, 0].clone()
    env.step(a)
    torch.testing.assert_close(env.controller.cmd.xdot_cmd[:, :3], x, atol=1e-5, rtol=0)
    F_x = env.controller.out.F_star[:, :, 0].sum(-1)
    assert float(F_x[0]) > 0.0 > float(F_x[1])
    dv = env.sim.com_vel[:, 0] - v0
    assert float(dv[0] - dv[1]) > 0.005, (
        f"CoM x velocity gain +cmd {float(dv[0]):+.4f} vs -cmd {float(dv[1]):+.4f}"
    )
    env.close()
