"""The library's mocap clips: names, provenance and licence, every gate passing, whole trials,
honest contacts and flights, compact files, make_mocap (on an excerpt in the repository: the
shipped clips' BVH files are not), and that each builds a MimicEnv that steps on CPU."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import numpy as np
import pytest
import torch
from test_motion_report import MOCAP_FAILS  # which gate each mocap clip fails (the library report)

import tasks
from hybridmimic_rl.motion import quality as Q
from hybridmimic_rl.motion.clip import load_clip
from hybridmimic_rl.motion.compact import load_compact, save_compact
from hybridmimic_rl.motion.library import (
    MOCAP_DIR,
    REPO_ROOT,
    library_motions,
    load_motion,
    mocap_motions,
    motion_path,
)
from hybridmimic_rl.motion.mocap_sources import (
    ACKNOWLEDGEMENT,
    DATA_COMMIT,
    LICENCE,
    SOURCES,
    MocapSource,
    source,
)
from robots.t1.constants import GRAVITY

MOCAP = tuple(s.name for s in SOURCES)
WHOLE_TRIALS = ("backstep_cmu",)


def test_library_names():
    assert mocap_motions() == tuple(sorted(MOCAP))  # every source has its file, no stray file
    assert {source(n).motion for n in MOCAP} <= set(library_motions())
    walk, walk_cmu = load_motion("walk"), load_motion("walk_cmu")
    assert walk.meta["made_by"] == "scripts/make_motions.py"  # "walk" stays the synthetic clip
    assert walk_cmu.meta["made_by"] == "scripts/make_mocap.py" and walk_cmu.meta["generator"] == "retarget"
    np.testing.assert_array_equal(walk.joint_pos, load_clip(motion_path("walk")).joint_pos)
    assert load_motion("walk_to_kneel").meta["made_by"] == "scripts/make_motions.py"  # Table V's clip


@pytest.mark.parametrize("name", MOCAP)
def test_mocap_clip_provenance_and_every_gate(name):
    """Provenance, and every gate of the library report (``clip_gates(dynamic=True)``): all pass but
    the ones ``MOCAP_FAILS`` names for the clip (measured and explained in docs/MOTIONS.md)."""
    clip = load_motion(name, fps_out=None)
    src = source(name)
    prov = clip.meta["mocap"]
    assert clip.fps == 50.0 and clip.meta["name"] == name
    assert prov["trial"] == src.trial and prov["repo_path"] == src.repo_path and prov["commit"] == src.commit
    assert prov["acknowledgement"] == ACKNOWLEDGEMENT and "NSF EIA-0196217" in ACKNOWLEDGEMENT
    assert clip.meta["licence"] == prov["licence"] == LICENCE and "mocap.cs.cmu.edu" in LICENCE
    first, last = clip.meta["bvh_frames"]
    assert clip.meta["frames_used"] == f"BVH frames {first}-{last} of {src.trial_frames}"
    assert 1 <= first < last <= src.trial_frames == clip.meta["bvh_frames_total"]
    res = Q.clip_gates(clip, dynamic=True)
    assert {g.name for g in res if not g.passed} == MOCAP_FAILS[name], "\n".join(str(g) for g in res)
    assert {g.name for g in res} >= {"glitch", "foot_skate", "foot_hover", "contact_schedule", "zmp",
                                     "joint_speed"}
    assert clip.contact.max(axis=0).min() == 1.0  # both feet are on the ground at some point
    assert (MOCAP_DIR / f"{name}.npz").stat().st_size < 10_000 + 120 * clip.num_frames  # meta + ~100 B/frame


@pytest.mark.parametrize("name", WHOLE_TRIALS)
def test_whole_trials(name):
    clip = load_motion(name, fps_out=None)
    assert clip.meta["bvh_frames"] == [1, source(name).trial_frames] and clip.num_frames / clip.fps > 6.0


@pytest.mark.parametrize("name", ("walk_cmu", "backstep_cmu", "sidestep_cmu", "walk_to_squat_cmu"))
def test_walking_clips_always_have_a_foot_down(name):
    clip = load_motion(name, fps_out=None)
    assert clip.meta["flights"] == [] and clip.meta["time_factor"] == 1.0
    assert clip.contact.max(axis=1).min() == 1.0  # no frame with both feet labelled off


@pytest.mark.parametrize("name", ("jump_cmu", "kick_cmu", "run_circle_cmu"))
def test_flights_fall_at_g_on_every_frame(name):
    clip = load_motion(name, fps_out=None)
    slow = source(name).slow  # run_circle_cmu: Froude timing slowed 2.1x
    assert clip.meta["time_factor"] == pytest.approx(np.sqrt(clip.meta["scale"]) * slow)  # Froude timing
    _, flight = Q.schedule_masks(clip.meta, clip.num_frames, clip.fps)
    com_z = Q.kinematics(Q.clip_qpos(clip)).com[:, 2]
    acc = np.concatenate([f.acc for f in Q.flights(com_z, flight, clip.fps)])
    assert acc.size >= 8 and np.abs(np.median(acc) + GRAVITY) < 0.01 * GRAVITY
    assert np.abs(acc + GRAVITY).max() < 0.1 * GRAVITY


def test_walk_to_squat_goes_deep_within_the_joint_limits():
    clip = load_motion("walk_to_squat_cmu", fps_out=None)
    q = Q.clip_qpos(clip)
    com = Q.kinematics(q).com[:, 2]
    assert com.min() < 0.75 * com[:25].mean()  # the CoM goes down by more than a quarter
    assert com[-1] < 0.85 * com[:25].mean()  # cut in the last squat, before the trial's fast stand-up
    assert clip.meta["trim_s"] == [0.0, 10.6] and clip.meta["floor_push"] and clip.meta["pushing_height"]
    knee = q[:, 7 + np.array([14, 20])].max()
    assert knee > 1.7 and Q.gate_joint_limits(q).passed  # knees bent past 97 deg, every hinge in range
    assert len(clip.meta["glitches"]) >= 4  # 139_06's tracking glitches (BVH frames 472-474, 678-680)


def test_compact_file_round_trip(tmp_path):
    clip = load_motion("walk_cmu", fps_out=None)
    path = save_compact(clip, tmp_path / "c.npz")
    back = load_compact(path)
    np.testing.assert_allclose(back.body_pos_w, clip.body_pos_w, atol=2e-6)  # float32 qpos
    np.testing.assert_array_equal(back.contact, clip.contact)
    assert back.meta["mocap"] == clip.meta["mocap"]
    at30 = load_motion(path, fps_out=30.0)
    assert at30.fps == 30.0 and abs(at30.duration - clip.duration) < 1 / 30


def make_mocap_module():
    spec = importlib.util.spec_from_file_location("make_mocap", REPO_ROOT / "scripts" / "make_mocap.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


EXCERPT = MocapSource("backstep_excerpt_cmu", "backstep", "76_11", "quick large steps backwards",
                      "76_11_excerpt.bvh", "data/076/76_11.bvh", DATA_COMMIT, 147,
                      excerpt="frame lines 0 and 1, 3, ..., 293 of 514 (60 fps)")
FAILING = MocapSource("kick_tail_cmu", "kick", "10_06", "soccer - kick ball", "10_06_excerpt.bvh",
                      "010/10_06.bvh", DATA_COMMIT, 77, excerpt="frame lines 0 and 401, 403, ..., 553 of 572")


def test_make_mocap_writes_a_passing_clip_with_provenance(tmp_path, capsys, monkeypatch):
    """The 76_11 excerpt with the stance balance step (as make_mocap retargets the clips it lists
    in ``BALANCE`` and ``PUSH``) passes every gate of the library report, zmp, vertical_force and
    joint_speed included: written."""
    mod = make_mocap_module()
    monkeypatch.setattr(mod, "BALANCE", mod.BALANCE | {EXCERPT.name})
    monkeypatch.setattr(mod, "PUSH", mod.PUSH | {EXCERPT.name})
    passed, row = mod.make_one(EXCERPT, Path("/nonexistent"), tmp_path)
    assert passed and row.startswith("| backstep_excerpt_cmu |")
    clip = load_compact(tmp_path / "backstep_excerpt_cmu.npz")
    assert clip.meta["frames_used"] == "BVH frames 1-147 of 147" and clip.meta["licence"] == LICENCE
    assert clip.meta["source"].endswith("(excerpt: data/mocap/cmu/76_11_excerpt.bvh)")
    assert clip.meta["balance"] and clip.meta["speed_limit"]
    assert all(g.passed for g in Q.clip_gates(clip, dynamic=True))  # the file, judged again
    again, _ = mod.make_one(EXCERPT, Path("/nonexistent"), tmp_path / "again")  # deterministic
    np.testing.assert_array_equal(load_compact(tmp_path / "again" / "backstep_excerpt_cmu.npz").joint_pos,
                                  clip.joint_pos)


def test_make_mocap_ships_no_clip_that_fails_a_gate(tmp_path, capsys):
    mod = make_mocap_module()
    stale = tmp_path / "kick_tail_cmu.npz"
    stale.write_bytes(b"an older clip")
    passed, _ = mod.make_one(FAILING, Path("/nonexistent"), tmp_path)
    assert not passed and not stale.exists()  # not written, and the old file is gone
    out = capsys.readouterr().out
    assert "NOT WRITTEN" in out and "glitch             FAIL" in out
    passed, _ = mod.make_one(FAILING, Path("/nonexistent"), tmp_path, keep_failed=True)
    assert not passed and stale.is_file()


def test_make_mocap_does_not_write_a_clip_failing_only_dynamic_gates(tmp_path, capsys):
    """The 76_11 excerpt without the balance step passes every kinematic gate, but its CoM stays
    between the feet in single support and dips faster than g: it fails the library report's zmp
    and vertical_force gates (nothing else), so make_mocap does not write it; --keep-failed does."""
    mod = make_mocap_module()
    assert EXCERPT.name not in mod.BALANCE
    passed, _ = mod.make_one(EXCERPT, Path("/nonexistent"), tmp_path)
    assert not passed and list(tmp_path.iterdir()) == []
    out = capsys.readouterr().out
    assert "NOT WRITTEN" in out and re.search(r"^ +zmp +FAIL +-0\.", out, re.M), out
    assert re.search(r"^ +vertical_force +FAIL +-", out, re.M), out
    assert not re.search(r"^ +(?!zmp |vertical_force )\w+ +FAIL ", out, re.M), out  # no other gate fails
    passed, _ = mod.make_one(EXCERPT, Path("/nonexistent"), tmp_path, keep_failed=True)
    clip = load_compact(tmp_path / "backstep_excerpt_cmu.npz")
    failed = [g.name for g in Q.clip_gates(clip, dynamic=True) if not g.passed]
    assert not passed and failed == ["zmp", "vertical_force"]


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
