"""Tasks in gymnasium's registry: the round trip of every id, ``gymnasium.make``, a user's own task
(``train.py ext=``, ``play.py --import``), a user's clip folder (``$HYBRIDMIMIC_CLIPS``,
``tasks.register_clip_folder``) and collisions."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import pytest
import torch
from support import tiny_args

import tasks
from hybridmimic_rl.envs.mimic_env import MimicEnv
from hybridmimic_rl.rl.checkpoint import CheckpointError, load_checkpoint
from hybridmimic_rl.rl.play_cli import main as play_main
from hybridmimic_rl.rl.policy import policy_env_cfg
from hybridmimic_rl.rl.train_cli import build_setup
from tasks.__main__ import main as tasks_main
from tasks.agents import RunnerCfg

ROOT = Path(__file__).resolve().parents[1]
SUFFIX_TO_VARIANT = {
    "BeyondMimic": "beyondmimic",
    "Hybrid": "hybrid",
    "Hybrid-FCS": "hybrid_fcs",
    "Hybrid-FCS-RTC": "hybrid_fcs_rtc",
}
# the worked example of docs/USAGE.md ("Tasks of your own"), verbatim
USER_MODULE = '''"""My own task: T1-MyClip-Hybrid, my clip with a stronger GRF reward (and its -Play twin)."""

from pathlib import Path

import tasks

CLIP = str(Path(__file__).with_name("my_clip.npz"))


def my_clip_env_cfg():
    """A fresh env config of T1-MyClip-Hybrid."""
    cfg = tasks.env_cfg_for(CLIP, "hybrid")
    cfg.rewards.grf.weight = 0.25
    return cfg


tasks.register_task("T1-MyClip-Hybrid", env_cfg_entry_point=my_clip_env_cfg)
'''


@pytest.fixture
def scratch_registry():
    """Undo the test's registrations afterwards: gymnasium's registry is one per process."""
    saved = dict(gym.registry), dict(tasks.CLIPS), dict(tasks.MOTIONS)
    yield
    for live, old in zip((gym.registry, tasks.CLIPS, tasks.MOTIONS), saved, strict=True):
        live.clear()
        live.update(old)
    sys.modules.pop("my_clip_tasks", None)


@pytest.fixture
def user_module(tmp_path, sway_clip_path) -> Path:
    """``my_clip_tasks.py`` with its clip ``my_clip.npz`` next to it (in a folder of their own)."""
    pkg = tmp_path / "user"
    pkg.mkdir()
    shutil.copy(sway_clip_path, pkg / "my_clip.npz")
    (pkg / "my_clip_tasks.py").write_text(USER_MODULE)
    return pkg / "my_clip_tasks.py"


def clip_folder(path: Path, clip: str, *names: str) -> Path:
    path.mkdir(parents=True, exist_ok=True)
    for name in names:
        shutil.copy(clip, path / name)
    return path


def test_every_task_round_trips_through_gymnasium():
    ids = tasks.list_tasks()
    assert len(ids) >= 8 * 14  # 8 built-in + 6 mocap clips (at least), 4 variants, train + Play
    for task_id in ids:
        spec = gym.spec(task_id)
        assert spec.entry_point == "tasks.gym_env:MimicGymEnv" and spec.max_episode_steps is None
        assert spec.disable_env_checker and not spec.order_enforce  # make() adds no wrapper
        env_ep, agent_ep = spec.kwargs["env_cfg_entry_point"], spec.kwargs["rsl_rl_cfg_entry_point"]
        env_cfg, agent_cfg = tasks.get_cfgs(task_id)
        a, b = env_ep(), env_ep()
        assert a == env_cfg == b and a is not b and a.rewards is not b.rewards, task_id  # fresh
        assert agent_ep() == agent_cfg and isinstance(agent_cfg, RunnerCfg)
        assert tasks.load_cfg_from_registry(task_id, "env_cfg_entry_point") == env_cfg
        play = task_id.endswith("-Play")
        base = task_id.removesuffix("-Play")
        _, name, suffix = base.split("-", 2)
        assert env_cfg.variant == SUFFIX_TO_VARIANT[suffix] and env_cfg.command.motion == tasks.MOTIONS[name]
        assert agent_cfg.experiment_name == base  # a Play twin shares its training task's runs
        assert env_cfg.num_envs == (16 if play else 8192)
        assert env_cfg.events.enabled is env_cfg.terminations.enabled is (not play)
        assert env_cfg.command.adaptive is (not play) and env_cfg.observations.noise is (not play)


@pytest.mark.parametrize(
    "task_id",
    ["T1-Walk-Hybrid", "T1-WalkCMU-BeyondMimic-Play", "T1-JumpCMU-Hybrid-FCS", "T1-Kick-Hybrid-FCS-RTC-Play"],
)
def test_gymnasium_make_builds_and_steps(task_id):
    cfg, _ = tasks.get_cfgs(task_id)
    env = gym.make(task_id, cfg=cfg, num_envs=2, backend="mjc", device="cpu")
    assert isinstance(env, MimicEnv) and isinstance(env, gym.Env) and env.unwrapped is env  # no wrappers
    assert env.spec.id == task_id and env.cfg.num_envs == 2 and env.cfg.command.motion == cfg.command.motion
    assert cfg.num_envs in (16, 8192)  # the overrides went to a copy
    n = env.num_actions
    assert env.action_space.shape == (2, n) and env.single_action_space.shape == (n,)
    assert env.single_observation_space["policy"].shape == (392,)
    assert env.observation_space["critic"].shape == (2, 4 * 116)
    for _ in range(2):
        obs, rew, dones, extras = env.step(torch.zeros(2, env.num_actions))
    assert rew.shape == (2,) and bool(torch.isfinite(rew).all()) and obs["policy"].shape == (2, 392)
    env.close()


@pytest.mark.filterwarnings("ignore:.*render_mode='human'")
def test_gymnasium_make_takes_cfg_as_given_and_refuses_the_single_env_api():
    cfg, _ = tasks.get_cfgs("T1-Walk-BeyondMimic")
    cfg.num_envs, cfg.backend, cfg.device = 1, "mjc", "cpu"
    env = gym.make("T1-Walk-BeyondMimic", cfg=cfg)
    assert env.cfg is cfg  # as MimicEnv(cfg)
    with pytest.raises(NotImplementedError, match="no reset"):
        env.reset()
    with pytest.raises(ValueError, match="render_mode='human'"):
        gym.make("T1-Walk-BeyondMimic", cfg=cfg, render_mode="human")


def test_user_module_registers_its_task(user_module, scratch_registry, capsys):
    assert tasks_main(["--import", str(user_module)]) == 0  # python -m tasks --import FILE
    assert "T1-MyClip-Hybrid\nT1-MyClip-Hybrid-Play\n" in capsys.readouterr().out
    assert {"T1-MyClip-Hybrid", "T1-MyClip-Hybrid-Play"} <= set(tasks.list_tasks())
    env_cfg, agent = tasks.get_cfgs("T1-MyClip-Hybrid")
    assert env_cfg.command.motion == str(user_module.with_name("my_clip.npz"))
    assert env_cfg.rewards.grf.weight == 0.25
    assert agent.experiment_name == "T1-MyClip-Hybrid"
    play, _ = tasks.get_cfgs("T1-MyClip-Hybrid-Play")
    assert play.rewards.grf.weight == 0.25 and play.num_envs == 16 and not play.events.enabled
    env = gym.make("T1-MyClip-Hybrid", cfg=env_cfg, num_envs=2, backend="mjc", device="cpu")
    assert bool(torch.isfinite(env.step(torch.zeros(2, 54))[1]).all())
    # the Isaac Lab form: gymnasium.register with "module:attr" entry points
    gym.register(
        id="T1-MyClip-BeyondMimic",
        entry_point="tasks.gym_env:MimicGymEnv",
        disable_env_checker=True,
        order_enforce=False,
        kwargs={
            "env_cfg_entry_point": "my_clip_tasks:my_clip_env_cfg",
            "rsl_rl_cfg_entry_point": "tasks.agents:RunnerCfg",
        },
    )
    cfg, agent = tasks.get_cfgs("T1-MyClip-BeyondMimic")
    assert cfg.rewards.grf.weight == 0.25 and isinstance(agent, RunnerCfg)
    with pytest.raises(tasks.TaskRegistrationError, match="'T1-MyClip-Hybrid' is already registered"):
        tasks.register_task("T1-MyClip-Hybrid", env_cfg_entry_point=RunnerCfg)
    with pytest.raises(tasks.TaskRegistrationError, match="ends in '-Play'"):
        tasks.register_task("T1-Other-Hybrid-Play", env_cfg_entry_point=RunnerCfg)


def test_user_task_trains_with_train_py_ext_and_plays_with_import(user_module, tmp_path, scratch_registry):
    clip = str(user_module.with_name("my_clip.npz"))
    args = tiny_args(clip, tmp_path / "logs", task="T1-MyClip-Hybrid", iters=1, extra=("ext=my_clip_tasks",))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(user_module.parent), str(ROOT)])}
    r = subprocess.run(
        [sys.executable, str(ROOT / "train.py"), *args], cwd=ROOT, env=env, capture_output=True, text=True
    )
    assert r.returncode == 0, r.stdout + r.stderr
    assert "[train] task T1-MyClip-Hybrid (hybrid)" in r.stdout
    (ckpt,) = (tmp_path / "logs" / "T1-MyClip-Hybrid").glob("*/model_1.pt")
    infos = load_checkpoint(ckpt)["infos"]
    assert infos["task_id"] == "T1-MyClip-Hybrid" and infos["env_cfg"]["rewards"]["grf"]["weight"] == 0.25
    assert infos["ext_modules"] == ["my_clip_tasks"]  # recorded: the error below names the module
    unknown = "unknown task 'T1-MyClip-Hybrid-Play'.*pass --import my_clip_tasks$"
    with pytest.raises(CheckpointError, match=unknown):
        policy_env_cfg(load_checkpoint(ckpt))  # not imported in this process yet
    out = tmp_path / "play.rrd"
    argv = ["--import", str(user_module), "--checkpoint", str(ckpt), "--steps", "3", "--out", str(out)]
    assert play_main([*argv, "--device", "cpu"]) == 0 and out.is_file()


def test_clip_folder_in_env_var_makes_tasks(tmp_path, sway_clip_path):
    folder = clip_folder(tmp_path / "clips", sway_clip_path, "my_clip.npz", "side-sway.npz")
    (folder / "notes.txt").write_text("not a clip")
    env = {**os.environ, "PYTHONPATH": str(ROOT), tasks.CLIPS_ENV_VAR: str(folder)}
    r = subprocess.run(
        [sys.executable, "-m", "tasks", "--clips"], cwd=ROOT, env=env, capture_output=True, text=True
    )
    assert r.returncode == 0, r.stderr
    motion = dict(line.split("\t") for line in r.stdout.splitlines())
    for name, file in (("MyClip", "my_clip.npz"), ("SideSway", "side-sway.npz")):
        for task_id in tasks.clip_task_ids(name):
            assert motion[task_id] == str(folder.resolve() / file), task_id
    assert motion["T1-Walk-Hybrid"] == "walk" and motion["T1-WalkCMU-Hybrid"] == "walk_cmu"
    assert len(motion) == len(tasks.list_tasks()) + 16


def test_register_clip_folder_adds_each_clip_file(tmp_path, sway_clip_path, scratch_registry):
    folder = clip_folder(tmp_path / "clips", sway_clip_path, "my_clip.npz")
    ids = tasks.register_clip_folder(str(folder))
    assert ids == tasks.clip_task_ids("MyClip") and set(ids) <= set(tasks.list_tasks())
    env = gym.make("T1-MyClip-Hybrid-FCS", num_envs=2, backend="mjc", device="cpu")
    assert bool(torch.isfinite(env.step(torch.zeros(2, 52))[1]).all())
    assert tasks.register_clip_folder(str(folder)) == ids  # the same clips again: nothing new
    shutil.copy(sway_clip_path, folder / "second_clip.npz")  # add a clip file -> its tasks exist
    assert tasks.register_clip_folder(str(folder)) == ids + tasks.clip_task_ids("SecondClip")
    assert tasks.register_clip(folder / "my_clip.npz") == ids[:8]  # the same file by another route
    assert tasks.register_clip(sway_clip_path, name="sway_again") == tasks.clip_task_ids("SwayAgain")


@pytest.mark.parametrize(
    ("files", "match"),
    [
        (("a_ok.npz", "walk.npz"), r"collision: folder .*walk\.npz would be 'Walk', the name of built-in"),
        (("walk_cmu.npz",), r"would be 'WalkCmu', the name of mocap .*walk_cmu\.npz"),  # case-insensitive
        (("my_clip.npz", "myClip.pkl"), r"'MyClip'.*rename one of the files"),
        (("wälk.npz",), r"clip name 'wälk' cannot name a task"),
        (("walk.bvh",), r"BVH files \(walk\.bvh\): retarget them"),
        (("notes.txt",), r"holds no clip files"),
    ],
)
def test_clip_folder_errors(tmp_path, sway_clip_path, files, match):
    before = tasks.list_tasks()
    folder = clip_folder(tmp_path / "clips", sway_clip_path, *files)
    with pytest.raises(tasks.TaskRegistrationError, match=match):
        tasks.register_clip_folder(str(folder))
    assert tasks.list_tasks() == before  # nothing registered


def test_bad_folders_modules_and_ids_fail_clearly(tmp_path, monkeypatch):
    with pytest.raises(tasks.TaskRegistrationError, match="'.*missing' is not a directory"):
        tasks.register_clip_folder(str(tmp_path / "missing"))
    monkeypatch.setenv(tasks.CLIPS_ENV_VAR, str(tmp_path / "missing"))
    with pytest.raises(tasks.TaskRegistrationError, match=r"\$HYBRIDMIMIC_CLIPS: clip folder .* directory"):
        tasks.register_library()
    with pytest.raises(ValueError, match="cannot import 'no_such_tasks_module'.*PYTHONPATH"):
        build_setup(["ext=no_such_tasks_module", "task=T1-Walk-Hybrid"], cuda=False)
    with pytest.raises(tasks.TaskRegistrationError, match="'nowhere/my_tasks.py': no such file"):
        tasks.import_modules("nowhere/my_tasks.py")
    with pytest.raises(tasks.TaskRegistrationError, match="'T1-Walk-Hybrid' is already registered"):
        tasks.register_task("T1-Walk-Hybrid", env_cfg_entry_point=RunnerCfg)
    with pytest.raises(tasks.TaskRegistrationError, match="'tasks.agents:NoSuchCfg'.*no attribute"):
        tasks.cfgs.resolve_entry_point("tasks.agents:NoSuchCfg", "env_cfg_entry_point")
