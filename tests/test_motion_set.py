"""Motion sets (issue 25): the set forms of ``command.motion``, the flat clip table, the env with
clips of different lengths and rates, per-env time-outs, the adaptive sampler over (clip, bin),
the per-clip statistics, and the one-clip set against the single-clip task."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from hybridmimic_rl.envs import MimicEnv, MimicEnvCfg
from hybridmimic_rl.envs.commands import MotionTensors
from hybridmimic_rl.envs.config import CommandCfg
from hybridmimic_rl.envs.sampling import AdaptiveSampler
from hybridmimic_rl.motion import clip_from_trajectory, save_clip
from hybridmimic_rl.motion.clip import contact_schedule
from hybridmimic_rl.motion.motion_set import ClipSet, MotionSetError, load_motion_set, resolve_motion_set
from robots.t1 import constants as C

DT = 0.02


def sway(frames: int, fps: float, amp: float = 0.3, lift: float = 0.0):
    """A standing clip whose waist and arms sway with amplitude ``amp`` (rad); ``lift`` raises the
    whole reference (m), so a robot started on it falls away from it."""
    t = np.arange(frames) / fps
    jp = np.tile(C.DEFAULT_JOINT_POS, (frames, 1))
    for j, s in (("Waist", 1.0), ("Left_Shoulder_Pitch", 1.5), ("Right_Shoulder_Pitch", -1.5)):
        jp[:, C.JOINT_NAMES.index(j)] += s * amp * np.sin(2 * np.pi * t)
    root = np.tile([0.0, 0.0, C.DEFAULT_BASE_HEIGHT + lift], (frames, 1))
    return clip_from_trajectory(root, np.tile([1.0, 0.0, 0.0, 0.0], (frames, 1)), jp, fps)


# three clips of different lengths and rates: 0.3 s at 50 Hz, 0.6 s at 30 Hz, 0.8 s at 25 Hz
CLIPS = {"a": (16, 50.0, 0.1), "b": (19, 30.0, 0.3), "c": (21, 25.0, 0.5)}
STEPS_TO_END = {"a": 15, "b": 30, "c": 40}  # first k with k dt + dt / 2 > duration (time-out rule)


@pytest.fixture(scope="module")
def three():
    clips = tuple(sway(n, fps, amp) for n, fps, amp in CLIPS.values())
    return ClipSet(tuple(CLIPS), clips, (1 / 3, 1 / 3, 1 / 3))


def lerp_ref(clip, t: float) -> np.ndarray:
    """Joint positions of ``clip`` at ``t`` s, interpolated in float64 at the clip's own rate."""
    f = min(max(t, 0.0), clip.duration) * clip.fps
    i = min(int(np.floor(f)), clip.num_frames - 2)
    a = f - i
    return (1 - a) * clip.joint_pos[i] + a * clip.joint_pos[i + 1]


def env_cfg(variant: str = "beyondmimic", num_envs: int = 12, **cmd) -> MimicEnvCfg:
    cfg = MimicEnvCfg(num_envs=num_envs, variant=variant, backend="mjc", seed=1)
    cfg.events.enabled = False
    cfg.observations.noise = False
    for k, v in cmd.items():
        setattr(cfg.command, k, v)
    return cfg


# ---------------------------------------------------------------- set specs


def test_set_forms_and_their_errors(tmp_path, sway_clip_path):
    m = resolve_motion_set("walk")
    assert m.is_single and m.names == ("walk",) and m.entries[0].motion == "walk"
    m = resolve_motion_set(f"walk,kick:2,{sway_clip_path}:0.5")
    assert m.names == ("walk", "kick", "sway") and [e.weight for e in m.entries] == [1.0, 2.0, 0.5]
    paper = resolve_motion_set("paper7")
    assert paper.names == ("walk", "sidestep", "backstep", "kick", "walk_to_kneel", "run_circle", "jump")
    loco = {e.name: e for e in resolve_motion_set("locomotion").entries}
    assert loco["sidestep"].fps == 30.0 and loco["run_circle"].weight == 2.0 and loco["walk"].fps == 50.0
    (tmp_path / "clips").mkdir()
    for name in ("b.npz", "a.npz"):
        (tmp_path / "clips" / name).write_bytes(open(sway_clip_path, "rb").read())
    assert resolve_motion_set(str(tmp_path / "clips")).names == ("a", "b")  # sorted by file name
    spec = {"name": "mine", "clips": ["walk", {"motion": "clips/a.npz", "weight": 3, "name": "sway_a"}]}
    (tmp_path / "mine.json").write_text(json.dumps(spec))
    m = resolve_motion_set(str(tmp_path / "mine.json"))
    assert m.name == "mine" and m.names == ("walk", "sway_a")
    assert m.entries[1].motion == str((tmp_path / "clips" / "a.npz").resolve())  # relative to the file
    s = load_motion_set(str(tmp_path / "mine.json"))
    assert s.weights == (0.25, 0.75) and len(s) == 2

    def bad(text: str, match: str, name: str = "bad.yaml") -> None:
        (tmp_path / name).write_text(text)
        with pytest.raises(MotionSetError, match=match) as e:
            load_motion_set(str(tmp_path / name))
        assert "\n" not in str(e.value)

    bad("clips: [walk, {motion: kick, wieght: 2}]", r"clips\[1\]: unknown key 'wieght'")
    bad("clips: [walk, {motion: kick, weight: -1}]", r"clips\[1\]: weight must be a number > 0")
    bad("clips: [walk, walk]", "two clips are named 'walk'")
    bad("clips: []", "'clips' must be a non-empty list")
    bad("clips: [walk, no_such_clip]", r"clip 'no_such_clip' \(.*no_such_clip\):.*not found|neither")
    bad("clips: [walk, {motion: kick, fps: 0}]", r"clips\[1\].fps must be a frame rate")
    bad("clips: [walk\n  - kick", "not valid YAML")
    with pytest.raises(MotionSetError, match="file not found"):
        resolve_motion_set(str(tmp_path / "nowhere.yaml"))


# ---------------------------------------------------------------- the flat table


def test_flat_table_samples_each_clip_at_its_own_rate(three):
    mt = MotionTensors(list(three.clips), torch.device("cpu"), names=three.names)
    assert mt.num_frames == 16 + 19 + 21 and mt._frames.shape[0] == 56  # the sum, not 3 x the longest
    assert mt.offsets_s == (0, 16, 35) and mt.durations_s == pytest.approx((0.3, 0.6, 0.8))
    rng = np.random.default_rng(0)
    clip = torch.tensor(rng.integers(0, 3, 200))
    t = torch.tensor(rng.uniform(-0.1, 0.9, 200), dtype=torch.float32)
    ref = mt.sample(t, clip)
    pairs = zip(clip.tolist(), t.tolist(), strict=True)
    want = np.stack([lerp_ref(three.clips[c], tt) for c, tt in pairs])
    np.testing.assert_allclose(ref.joint_pos.numpy(), want, atol=2e-5)
    for c in range(3):  # the set's rows of clip c are exactly the one-clip table of clip c
        one = MotionTensors(three.clips[c], torch.device("cpu")).sample(t)
        sel = mt.sample(t, torch.full_like(clip, c))
        for name in ("joint_pos", "body_pos_w", "body_quat_w", "body_ang_vel_w", "contact"):
            assert torch.equal(getattr(sel, name), getattr(one, name)), (c, name)
    with pytest.raises(ValueError, match="a set of 3 clips has one per clip"):
        mt.duration  # noqa: B018


# ---------------------------------------------------------------- the env


def test_env_resets_each_env_at_its_own_clips_end(three):
    """Clips of 0.3 / 0.6 / 0.8 s at 50 / 30 / 25 Hz in one env: every episode times out after the
    steps of its own clip; the reference of each env is its clip's, interpolated at its rate."""
    env = MimicEnv(_play_cfg(), clip=three)
    assert set(env.clip_idx.tolist()) == {0, 1, 2}
    N = env.num_envs
    start = torch.zeros(N, dtype=torch.long)
    lengths: dict[str, list[int]] = {k: [] for k in CLIPS}
    for k in range(1, 91):
        clip_before = env.clip_idx.clone()
        _, _, dones, extras = env.step(torch.zeros(N, env.num_actions))
        assert torch.equal(dones, extras["time_outs"])  # terminations off: only the clips' ends
        for e in torch.nonzero(dones).flatten().tolist():
            lengths[three.names[clip_before[e]]].append(k - int(start[e]))
            start[e] = k
        for e in range(N):  # reference of the env's clip at its phase (done envs: phase 0 of the next)
            c, ph = int(env.clip_idx[e]), (k - int(start[e])) * DT
            np.testing.assert_allclose(env.ref.joint_pos[e].numpy(), lerp_ref(three.clips[c], ph), atol=2e-5)
    for name, got in lengths.items():
        assert got and set(got) == {STEPS_TO_END[name]}, (name, got)


def _play_cfg(variant: str = "beyondmimic") -> MimicEnvCfg:
    cfg = env_cfg(variant, fixed_start_phase=0.0, adaptive=False)
    cfg.terminations.enabled = False
    return cfg


def test_fcs_contact_schedule_follows_each_envs_clip(three):
    env = MimicEnv(_play_cfg("hybrid_fcs"), clip=three)
    schedules = [contact_schedule(c) for c in three.clips]
    assert torch.equal(env.motion.contact, torch.tensor(np.concatenate(schedules), dtype=torch.float32))
    for k in range(1, 12):
        env.step(torch.zeros(env.num_envs, env.num_actions))
        for e in range(env.num_envs):
            c = int(env.clip_idx[e])
            frame = int(round(k * DT * three.clips[c].fps))  # the nearer frame of phase k dt
            np.testing.assert_array_equal(env.ref_contact[e].numpy(), schedules[c][frame])
    assert set(env.w.flatten().tolist()) <= {0.0, 1.0}  # w from each clip's schedule


# ---------------------------------------------------------------- adaptive sampling over (clip, bin)


def test_sampler_over_clips_and_bins_against_hand_computation():
    """Clips of 2 s and 3 s (1 s bins), weights 1 : 3, a forward kernel of 2 taps: the flat-bin
    probabilities written out by hand, failures raising the failing clip, draws matching them."""
    cfg = CommandCfg(adaptive_alpha=0.5, adaptive_kernel_size=2, adaptive_lambda=0.8)
    s = AdaptiveSampler([2.0, 3.0], cfg, torch.device("cpu"), torch.Generator().manual_seed(0), (1.0, 3.0))
    assert s.clip_bins == (2, 3) and s.num_bins == 5
    np.testing.assert_allclose(s.clip_probabilities().numpy(), [0.25, 0.75], atol=1e-6)
    s.update(torch.tensor([1.5, 0.2, 2.9]), clip=torch.tensor([0, 1, 1]))  # clip 0 bin 1, clip 1 bins 0, 2
    floor = np.array([0.1 * 0.25 / 2] * 2 + [0.1 * 0.75 / 3] * 3)
    raw = floor + 0.5 * np.array([0, 1, 1, 0, 1])
    k = np.array([1.0, 0.8]) / 1.8
    nxt = [1, 1, 3, 4, 4]  # the next bin within the same clip (its last bin repeated)
    sm = np.array([k[0] * raw[b] + k[1] * raw[nxt[b]] for b in range(5)])
    p = s.probabilities().numpy()
    np.testing.assert_allclose(p, sm / sm.sum(), rtol=1e-5)
    np.testing.assert_allclose(s.clip_probabilities().numpy(), [p[:2].sum(), p[2:].sum()], rtol=1e-5)
    np.testing.assert_allclose(s.clip_failures().numpy(), [0.5, 1.0])
    clip, t = s.draw(20000)
    assert float(t.min()) >= 0.0 and bool((t <= torch.tensor([2.0, 3.0])[clip]).all())
    freq = torch.bincount(s.bin_of(t, clip), minlength=5).float() / 20000
    np.testing.assert_allclose(freq.numpy(), p, atol=0.01)


def test_sampling_moves_toward_the_clip_that_fails():
    """A 2-clip set whose second reference floats 0.4 m above the floor: its episodes end in an
    anchor-height termination, the first clip's never do; the sampler's start probability moves to
    the failing clip and the per-clip statistics show the falls where they happen."""
    clips = ClipSet(("stand", "float"), (sway(100, 50.0, 0.05), sway(100, 50.0, 0.05, lift=0.4)), (0.5, 0.5))
    cfg = env_cfg("beyondmimic", num_envs=8, adaptive_alpha=0.2)
    env = MimicEnv(cfg, clip=clips)
    p0 = env.sampler.clip_probabilities().tolist()
    assert p0 == pytest.approx([0.5, 0.5])
    for _ in range(40):
        env.step(torch.zeros(env.num_envs, env.num_actions))
    p = env.sampler.clip_probabilities().tolist()
    assert p[1] > 0.8 and p[0] < 0.2, p
    fails = env.sampler.clip_failures().tolist()
    assert fails[0] == 0.0 and fails[1] > 0.0
    rows = {r["clip"]: r for r in env.clip_stats.summary()}
    assert sum(r["env_steps"] for r in rows.values()) == 40 * env.num_envs
    assert rows["stand"]["falls_per_1k"] == 0.0 and rows["float"]["falls_per_1k"] > 0.0
    assert rows["float"]["episodes"] > 0 and 0.0 < rows["float"]["mean_episode_s"] < 0.8
    assert rows["float"]["sampling_prob"] == pytest.approx(p[1], abs=1e-6)
    assert env.clip_stats.summary()[0]["env_steps"] == 0  # summaries reset the sums


def test_a_clip_that_cannot_load_names_itself(tmp_path):
    """Missing, truncated or NaN: the env refuses the set before building anything, in one line
    naming the set and the clip (train.py's pre-flight check: test_motion_set_cli)."""
    good = save_clip(sway(20, 50.0), tmp_path / "good.npz")
    with np.load(good) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["joint_pos"] = arrays["joint_pos"].copy()
    arrays["joint_pos"][5, 3] = np.nan
    np.savez(tmp_path / "nan.npz", **arrays)
    np.savez(tmp_path / "cut.npz", joint_pos=arrays["joint_pos"])
    cases = {
        f"{good},{tmp_path / 'nan.npz'}": r"clip 'nan' \(.*nan.npz\): .*'joint_pos' has a non-finite value",
        f"{good},{tmp_path / 'cut.npz'}:2": r"clip 'cut' \(.*cut.npz\): .*match no known motion format",
        f"{good},{tmp_path / 'gone.npz'}": r"clip 'gone' \(.*gone.npz\): .*nor an existing file",
    }
    for spec, match in cases.items():
        cfg = env_cfg(num_envs=1)
        cfg.command.motion = spec
        with pytest.raises(MotionSetError, match=match) as e:
            MimicEnv(cfg)
        assert "\n" not in str(e.value) and str(e.value).startswith(f"motion set {spec!r}: clip ")
