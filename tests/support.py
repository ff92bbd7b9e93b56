"""Helpers shared by the test modules (no test module imports another; fixtures are in
``conftest.py``): independent references for the centroidal controller (float64 dense KKT solves,
MuJoCo C model terms) and adapters from a flat ``{name: array}`` case to its typed inputs; small
clips and env / runner builders; a toy rsl-rl VecEnv for the runner glue.

``python tests/support.py LOG_DIR ITERS [STEP_SLEEP]`` trains the toy env (the SIGINT test runs it
in a subprocess)."""

from __future__ import annotations

import sys

import mujoco
import numpy as np
import torch
from tensordict import TensorDict

from hybridmimic_rl.control import (
    CentroidalParams,
    ControllerCommand,
    ControllerNoise,
    ControllerOutput,
    ControllerState,
    centroidal_np,
    centroidal_torch,
)
from hybridmimic_rl.envs import MimicEnv, MimicEnvCfg
from hybridmimic_rl.motion import clip_from_trajectory
from hybridmimic_rl.rl.overrides import to_plain
from hybridmimic_rl.rl.train_cli import build_setup, run_training
from robots.t1 import constants as C
from robots.t1.constants import FOOT_SITES, NUM_JOINTS, T1_XML
from tasks.agents import ActorCfg, CriticCfg, RunnerCfg

P = CentroidalParams()


def skew_np(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def mjc_case(model, data):
    """Controller inputs of one MuJoCo state, computed directly from MuJoCo C."""
    mujoco.mj_forward(model, data)
    J = np.zeros((2, 6, model.nv))
    for i, s in enumerate(FOOT_SITES):
        mujoco.mj_jacSite(model, data, J[i, :3], J[i, 3:], model.site(s).id)
    m = float(model.body_mass[1:].sum())
    com = (model.body_mass[1:, None] * data.xipos[1:]).sum(0) / m
    I_c = np.zeros((3, 3))
    for b in range(1, model.nbody):
        R = data.ximat[b].reshape(3, 3)
        d = data.xipos[b] - com
        I_c += R @ np.diag(model.body_inertia[b]) @ R.T + model.body_mass[b] * (
            d @ d * np.eye(3) - np.outer(d, d)
        )
    r = np.stack([data.site_xpos[model.site(s).id] - com for s in FOOT_SITES])
    return dict(J=J, H=data.qfrc_bias.copy(), r=r, m=m, I_c=I_c)


def random_cases(N, seed=0, w_range=(-3.0, 3.0)):
    """N random T1 states near the home pose with random commands (float64 numpy dict)."""
    model = mujoco.MjModel.from_xml_path(str(T1_XML))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(N):
        mujoco.mj_resetDataKeyframe(model, data, 0)
        data.qpos[7:] += rng.uniform(-0.2, 0.2, NUM_JOINTS)
        data.qvel[:] = rng.normal(0, 0.3, model.nv)
        rows.append(mjc_case(model, data))
    out = {k: np.array([row[k] for row in rows]) for k in rows[0]}
    out["xdot"] = rng.normal(0, 0.3, (N, 6))
    out["xdot_cmd"] = rng.normal(0, 0.3, (N, 6))
    out["u_ref"] = rng.normal(0, 5.0, (N, NUM_JOINTS))
    out["w"] = rng.uniform(*w_range, (N, 2))
    return out


def srb_A_np(m, I_c, r):
    I_inv = np.linalg.inv(I_c)
    return np.hstack(
        [np.block([[np.eye(3) / m, np.zeros((3, 3))], [I_inv @ skew_np(ri), I_inv]]) for ri in r]
    )


def kkt_reference(case, params=P):
    """F* (N, 12) from a float64 dense KKT solve, one env at a time."""
    W = params.torque_weight()
    Kc = np.tile(params.contact_weight(), 2)
    F = []
    for e in range(case["m"].shape[0]):
        Ja = case["J"][e].reshape(12, -1)[:, 6:].T
        w = np.clip(case["w"][e], params.w_min, params.w_max)
        Q = 2 * (Ja.T @ np.diag(W) @ Ja + np.diag(np.repeat(np.exp(-w), 6) * Kc))
        c = 2 * Ja.T @ (W * case["u_ref"][e])
        b = params.K_vel() * (case["xdot_cmd"][e] - case["xdot"][e]) - params.g_hat()
        A = srb_A_np(case["m"][e], case["I_c"][e], case["r"][e])
        K = np.block([[Q, A.T], [A, np.zeros((6, 6))]])
        F.append(np.linalg.solve(K, np.concatenate([-c, b]))[:12])
    return np.array(F)


def to_torch(case, dtype):
    return {k: torch.as_tensor(v, dtype=dtype) for k, v in case.items()}


def split_inputs(d: dict) -> tuple[ControllerState, ControllerCommand, ControllerNoise | None]:
    """A flat case (``J, H, r, m, I_c, xdot, xdot_cmd, u_ref, w`` [+ ``q_cmd``] [+ noise]) as the
    controller's typed inputs; the noise only if the case has ``mass_scale``."""
    noise = ControllerNoise.from_dict(d) if "mass_scale" in d else None
    return ControllerState.from_dict(d), ControllerCommand.from_dict(d), noise


def torch_controller(d: dict, params: CentroidalParams = P) -> ControllerOutput:
    """``centroidal_torch`` on a flat case of torch tensors."""
    state, cmd, noise = split_inputs(d)
    return centroidal_torch(state, cmd, params, noise)


def np_controller(d: dict, params: CentroidalParams = P) -> ControllerOutput:
    """``centroidal_np`` on a flat case of one robot's numpy arrays."""
    state, cmd, _ = split_inputs(d)
    return centroidal_np(state, cmd, params)


def warp_launch(ctl, d: dict, **pd) -> None:
    """``CentroidalWarp.launch`` on a flat case of tensors / wp.arrays (+ ``q_cmd``, noise);
    ``pd``: the PD-sum arguments (``qpos, qvel, ctrl, clip_ctrl, ctrl_copy``)."""
    state, cmd, noise = split_inputs(d)
    ctl.launch(state, cmd, noise, **pd)


def run(case, dtype=torch.float64, params=P, **kw):
    """``centroidal_torch`` on a numpy case (+ extra inputs ``kw``, e.g. the noise) as ``dtype``."""
    return torch_controller({**to_torch(case, dtype), **to_torch(kw, dtype)}, params)


def rel_err(F, ref):
    F = np.asarray(F, dtype=np.float64).reshape(ref.shape)
    return np.linalg.norm(F - ref, axis=-1) / np.linalg.norm(ref, axis=-1)


# ---------------------------------------------------------------- clips and envs (mjc backend)


def short_clip(frames: int = 16, fps: float = 50.0):
    """Standing pose walking forward slowly while turning, small sinusoidal arm / hip motion."""
    t = np.arange(frames) / fps
    jp = np.tile(C.DEFAULT_JOINT_POS, (frames, 1))
    for j, amp in (("Left_Shoulder_Pitch", 0.3), ("Right_Shoulder_Pitch", -0.3), ("Waist", 0.2)):
        jp[:, C.JOINT_NAMES.index(j)] += amp * np.sin(2 * np.pi * t)
    root = np.stack([0.2 * t, 0 * t, 0 * t + C.DEFAULT_BASE_HEIGHT], -1)
    yaw = 0.3 * t
    quat = np.stack([np.cos(yaw / 2), 0 * t, 0 * t, np.sin(yaw / 2)], -1)
    return clip_from_trajectory(root, quat, jp, fps)


def make_env(clip, variant="hybrid", num_envs=2, **kw) -> MimicEnv:
    cfg = MimicEnvCfg(num_envs=num_envs, variant=variant, backend="mjc")
    for k, v in kw.items():
        obj = cfg
        *path, last = k.split("__")
        for p in path:
            obj = getattr(obj, p)
        setattr(obj, last, v)
    return MimicEnv(cfg, clip=clip)


# ---------------------------------------------------------------- train.py on the real env, tiny sizes


TASK = "T1-Walk-Hybrid"


def make_sway_clip(path) -> str:
    """A 3 s standing clip (arms and waist swaying), feet flat: a quick-to-track test reference."""
    from hybridmimic_rl.motion import clip_from_trajectory, save_clip
    from robots.t1 import constants as C

    T, fps = 150, 50.0
    t = np.arange(T) / fps
    jp = np.tile(C.DEFAULT_JOINT_POS, (T, 1))
    for j, a in (("Left_Shoulder_Pitch", 0.4), ("Right_Shoulder_Pitch", -0.4), ("Waist", 0.2)):
        jp[:, C.JOINT_NAMES.index(j)] += a * np.sin(2 * np.pi * 0.5 * t)
    rp = np.tile([0.0, 0.0, C.DEFAULT_BASE_HEIGHT], (T, 1))
    rq = np.tile([1.0, 0.0, 0.0, 0.0], (T, 1))
    save_clip(clip_from_trajectory(rp, rq, jp, fps, meta={"name": "sway"}), path)
    return str(path)


def tiny_args(
    clip: str, log_root, task: str = TASK, iters: int = 2, extra: tuple[str, ...] = ()
) -> list[str]:
    return [
        f"task={task}",
        "num_envs=2",
        "device=cpu",
        "backend=mjc",
        f"max_iterations={iters}",
        f"log_root={log_root}",
        f"env.command.motion={clip}",
        "num_steps_per_env=8",
        "actor.hidden_dims=[32,32]",
        "critic.hidden_dims=[32,32]",
        "algorithm.num_mini_batches=2",
        "algorithm.num_learning_epochs=1",
        *extra,
    ]


def train_tiny(tmp_path, clip: str, **kw):
    setup = build_setup(tiny_args(clip, tmp_path / "logs", **kw), cuda=False)
    return run_training(setup, log_dir=tmp_path / "run")


# ---------------------------------------------------------------- a toy VecEnv for the runner glue


class PointEnv:
    num_actions = 2
    max_episode_length = 50

    def __init__(self, num_envs: int = 4, seed: int = 0, step_sleep: float = 0.0) -> None:
        self.num_envs = num_envs
        self.device = "cpu"
        self.cfg = {"name": "point", "num_envs": num_envs}
        self.gen = torch.Generator().manual_seed(seed)
        self.pos = torch.zeros(num_envs, 2)
        self.vel = torch.zeros(num_envs, 2)
        self.episode_length_buf = torch.zeros(num_envs, dtype=torch.long)
        self.step_sleep = step_sleep
        self._reset(torch.arange(num_envs))

    def _reset(self, ids: torch.Tensor) -> None:
        self.pos[ids] = torch.rand(len(ids), 2, generator=self.gen) * 2 - 1
        self.vel[ids] = 0.0
        self.episode_length_buf[ids] = 0

    def get_observations(self) -> TensorDict:
        return TensorDict(
            {"policy": torch.cat([self.pos, self.vel], -1), "critic": self.pos.norm(dim=-1, keepdim=True)},
            batch_size=[self.num_envs],
        )

    def step(self, actions: torch.Tensor):
        if self.step_sleep:
            import time

            time.sleep(self.step_sleep)
        self.vel = 0.1 * actions.clamp(-1, 1)
        self.pos = self.pos + self.vel
        dist = self.pos.norm(dim=-1)
        rew = -dist - 0.01 * actions.square().sum(-1)
        self.episode_length_buf += 1
        time_outs = self.episode_length_buf >= self.max_episode_length
        dones = time_outs.clone()
        extras = {"time_outs": time_outs, "log": {"/reward/dist": torch.exp(-4 * dist**2).mean()}}
        ids = dones.nonzero().flatten()
        if len(ids):
            self._reset(ids)
        return self.get_observations(), rew, dones.long(), extras


def toy_train_cfg(hidden=(16, 16), **alg) -> dict:
    cfg = RunnerCfg(
        num_steps_per_env=16,
        save_interval=1000,
        actor=ActorCfg(hidden_dims=hidden),
        critic=CriticCfg(hidden_dims=hidden),
        # the toy env's "critic" group holds only a privileged extra (MimicEnv's holds everything)
        obs_groups={"actor": ["policy"], "critic": ["policy", "critic"]},
    )
    cfg.algorithm.num_mini_batches = 2
    cfg.algorithm.num_learning_epochs = 2
    for k, v in alg.items():
        setattr(cfg.algorithm, k, v)
    d = to_plain(cfg)
    return d


def make_runner(log_dir, num_envs=4, seed=0, step_sleep=0.0, task_id="Toy-Point-Hybrid", variant="hybrid",
                print_block=False):  # fmt: skip
    from hybridmimic_rl.rl.runner import HybridRunner

    torch.manual_seed(seed)
    env = PointEnv(num_envs, seed, step_sleep)
    return HybridRunner(
        env,
        toy_train_cfg(),
        str(log_dir) if log_dir else None,
        "cpu",
        task_id=task_id,
        variant=variant,
        env_cfg=env.cfg,
        print_block=print_block,
    )


if __name__ == "__main__":  # pragma: no cover
    r = make_runner(sys.argv[1], step_sleep=float(sys.argv[3]) if len(sys.argv) > 3 else 0.0)
    print("READY", flush=True)
    status = r.learn(int(sys.argv[2]))
    print(f"STATUS {status} {r.last_saved}", flush=True)


def steps_to_clip_end(t0: float, duration: float, dt: float = 0.02) -> int:
    """MimicEnv's time-out in float32: phase += dt each step until phase + dt / 2 > duration
    (the number of policy steps an episode started at phase ``t0`` lasts, no early termination)."""
    f32 = np.float32
    p, k = f32(t0), 0
    while True:
        k += 1
        p = f32(p + f32(dt))
        if f32(p + f32(0.5 * dt)) > f32(duration):
            return k
