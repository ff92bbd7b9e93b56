"""The library's mocap clips: names, provenance, gates, compact files, regeneration, and that
each builds a MimicEnv that steps on CPU."""

from __future__ import annotations

import numpy as np
import pytest
import torch

import tasks
from hybridmimic_rl.motion import quality as Q
from hybridmimic_rl.motion.clip import load_clip
from hybridmimic_rl.motion.compact import load_compact, save_compact
from hybridmimic_rl.motion.library import MOCAP_DIR, library_motions, load_motion, mocap_motions, motion_path
from hybridmimic_rl.motion.mocap_sources import ACKNOWLEDGEMENT, SOURCES, source

MOCAP = tuple(s.name for s in SOURCES)
# gates the retargeted clip fails, each explained in docs/MOTIONS.md
EXPLAINED = {"kick_cmu": {"flight_gravity"}}


def test_library_names():
    assert mocap_motions() == tuple(sorted(MOCAP))  # every source has its file, no stray file
    assert len(MOCAP) >= 5 and {source(n).motion for n in MOCAP} <= set(library_motions())
    assert set(MOCAP) <= set(library_motions())
    walk, walk_cmu = load_motion("walk"), load_motion("walk_cmu")
    assert walk.meta["made_by"] == "scripts/make_motions.py"  # "walk" stays the synthetic clip
    assert walk_cmu.meta["made_by"] == "scripts/make_mocap.py" and walk_cmu.meta["generator"] == "retarget"
    np.testing.assert_array_equal(walk.joint_pos, load_clip(motion_path("walk")).joint_pos)


@pytest.mark.parametrize("name", MOCAP)
def test_mocap_clip_provenance_and_gates(name):
    clip = load_motion(name, fps_out=None)
    src = source(name)
    prov = clip.meta["mocap"]
    assert clip.fps == 50.0 and clip.meta["name"] == name
    assert prov["trial"] == src.trial and prov["repo_path"] == src.repo_path and prov["commit"] == src.commit
    assert prov["acknowledgement"] == ACKNOWLEDGEMENT and "NSF EIA-0196217" in ACKNOWLEDGEMENT
    assert prov["source_repo"] == "una-dinosauria/cmu-mocap"
    first, last = clip.meta["bvh_frames"]
    assert 1 <= first < last and clip.meta["time_scale"] == src.time_scale
    failed = {g.name for g in Q.clip_gates(clip) if not g.passed}
    assert failed == EXPLAINED.get(name, set()), failed
    assert clip.contact.max(axis=0).min() == 1.0  # both feet are on the ground at some point
    assert (MOCAP_DIR / f"{name}.npz").stat().st_size < 40_000


def test_flight_clips_use_froude_timing():
    jump, walk = load_motion("jump_cmu", fps_out=None), load_motion("walk_cmu", fps_out=None)
    assert jump.meta["time_factor"] == pytest.approx(np.sqrt(jump.meta["scale"]))
    assert walk.meta["time_factor"] == 1.0
    g = next(g for g in Q.clip_gates(jump) if g.name == "flight_gravity")
    assert g.passed


def test_compact_file_round_trip(tmp_path):
    clip = load_motion("backstep_cmu", fps_out=None)
    path = save_compact(clip, tmp_path / "c.npz")
    back = load_compact(path)
    np.testing.assert_allclose(back.body_pos_w, clip.body_pos_w, atol=2e-6)  # float32 qpos
    np.testing.assert_array_equal(back.contact, clip.contact)
    assert back.meta["mocap"] == clip.meta["mocap"]
    at30 = load_motion(path, fps_out=30.0)
    assert at30.fps == 30.0 and abs(at30.duration - clip.duration) < 1 / 30


def test_make_mocap_regenerates_the_stored_clip(tmp_path):
    import importlib.util

    from hybridmimic_rl.motion.library import REPO_ROOT

    spec = importlib.util.spec_from_file_location("make_mocap", REPO_ROOT / "scripts" / "make_mocap.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.main(["--only", "backstep_cmu", "--out", str(tmp_path)]) == 0
    new, old = load_compact(tmp_path / "backstep_cmu.npz"), load_motion("backstep_cmu", fps_out=None)
    np.testing.assert_allclose(new.joint_pos, old.joint_pos, atol=1e-6)
    np.testing.assert_array_equal(new.contact, old.contact)


@pytest.mark.parametrize("name", MOCAP)
def test_mocap_clip_builds_and_steps_a_mimic_env(name):
    env = tasks.make("T1-Walk-Hybrid", motion=name, num_envs=2, backend="mjc", device="cpu")
    assert env.motion.duration == pytest.approx(load_motion(name).duration)
    obs = env.get_observations()
    for _ in range(3):
        obs, rew, done, _ = env.step(torch.zeros(2, env.num_actions))
    assert bool(torch.isfinite(obs["policy"]).all()) and bool(torch.isfinite(rew).all())


def test_mocap_clip_by_path_override():
    env = tasks.make("T1-Jump-Hybrid-FCS", motion=str(MOCAP_DIR / "jump_cmu.npz"), num_envs=2, backend="mjc",
                     device="cpu")
    obs, rew, _, _ = env.step(torch.zeros(2, env.num_actions))
    assert bool(torch.isfinite(rew).all())
