"""What a captured (CUDA-graph) env step relies on, checked on the cpu: the step core keeps its
state in persistent buffers, outputs handed out survive the next step, and the graph switch is
validated. The capture itself needs a GPU: ``bench/check_cuda.py`` compares replayed and eager
steps there."""

from __future__ import annotations

import pytest
import torch
from support import make_env, short_clip
from torch.utils._python_dispatch import TorchDispatchMode

from hybridmimic_rl.envs import MimicEnvCfg
from hybridmimic_rl.envs.commands import RefState

# Attributes a step *creates* (a replay rewrites them in the graph's pool; MimicEnv hands out copies).
STEP_OUTPUTS = {"ref", "ref_body_pos_rel", "ref_body_quat_rel", "_out", "_obs"}
COMPONENTS = ("controller", "sampler", "history", "ctrl_noise", "scales", "motion")


def tensor_buffers(env) -> dict[str, int]:
    """``name -> data_ptr`` of every tensor attribute of the env and its components."""
    out = {}
    for owner, obj in [("env", env)] + [(c, getattr(env, c)) for c in COMPONENTS]:
        for name, v in vars(obj).items():
            if owner == "env" and name in STEP_OUTPUTS:
                continue
            if isinstance(v, torch.Tensor):
                out[f"{owner}.{name}"] = v.data_ptr()
            elif isinstance(v, RefState):
                raise AssertionError(f"{owner}.{name}: a RefState outside the step outputs")
    return out


@pytest.mark.parametrize("variant", ["hybrid_fcs", "beyondmimic"])
def test_step_state_lives_in_persistent_buffers(variant):
    """Resets, pushes, adaptive sampling and the FCS contact labels all write in place: a graph
    replay reads the buffers the capture saw (a reassigned attribute would freeze its value)."""
    env = make_env(short_clip(frames=8), variant, num_envs=3, events__push_interval_s=(0.02, 0.04))
    env.step(torch.zeros(3, env.num_actions))
    before = tensor_buffers(env)
    assert "env.ref_contact" in before and "sampler.failed_count" in before
    done_any = False
    for _ in range(12):  # an 8-frame clip times out every few steps; pushes every 1-2 steps
        _, _, dones, _ = env.step(0.3 * torch.randn(3, env.num_actions))
        done_any |= bool(dones.any())
    assert done_any
    after = tensor_buffers(env)
    moved = sorted(k for k in before if after.get(k) != before[k])
    assert not moved, f"step reassigned state tensors: {moved}"
    assert set(after) == set(before)


def test_outputs_survive_the_next_step():
    """rsl-rl keeps the observation of step t (storage) while it runs step t+1: what ``step``
    returns must not alias buffers the next step writes."""
    env = make_env(short_clip(), "hybrid", num_envs=2)
    obs, rew, dones, extras = env.step(torch.zeros(2, env.num_actions))
    kept = {k: v.clone() for k, v in obs.items()}
    log = {k: float(v) for k, v in extras["log"].items()}
    env.step(0.5 * torch.ones(2, env.num_actions))
    for k, v in kept.items():
        assert torch.equal(obs[k], v), k
    assert {k: float(v) for k, v in extras["log"].items()} == log


def test_episode_length_assignment_copies_in_place():
    env = make_env(short_clip(), "beyondmimic", num_envs=2)
    buf = env.episode_length_buf
    env.episode_length_buf = torch.tensor([7, 3])  # rsl-rl's init_at_random_ep_len assigns
    assert env.episode_length_buf is buf and buf.tolist() == [7, 3]


def test_cuda_graph_switch_is_validated():
    assert not MimicEnvCfg(backend="mjc").uses_cuda_graph
    assert not MimicEnvCfg(backend="warp", device="cpu").uses_cuda_graph
    assert MimicEnvCfg(backend="warp", device="cuda").uses_cuda_graph
    assert not MimicEnvCfg(backend="warp", device="cuda", backend_cfg={"graph": False}).uses_cuda_graph
    assert not MimicEnvCfg(backend="warp", device="cuda", cuda_graph=False).uses_cuda_graph
    with pytest.raises(ValueError, match="cuda_graph=True needs backend='warp' on a cuda device"):
        MimicEnvCfg(backend="mjc", cuda_graph=True).validate()
    with pytest.raises(ValueError, match="cuda_graph must be None, True or False"):
        MimicEnvCfg(cuda_graph="yes").validate()


class HostReadDetector(TorchDispatchMode):
    """Records the torch ops that read device data on the host (or copy host data in): under CUDA
    graph capture each of them raises or freezes a value. ``paused`` skips the simulator's own calls
    (on the cpu backend they are MuJoCo C; on cuda they are Warp kernels recorded into the graph)."""

    SYNC = {"_local_scalar_dense", "nonzero", "masked_select", "masked_scatter", "unique_consecutive",
            "_unique2", "unique_dim", "equal", "lift_fresh", "lift_fresh_copy", "bincount"}  # fmt: skip

    def __init__(self) -> None:
        super().__init__()
        self.found: list[str] = []
        self.paused = False

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        kwargs = kwargs or {}
        name = func.overloadpacket.__name__
        if not self.paused:
            bool_index = name in ("index", "index_put", "index_put_") and any(
                isinstance(i, torch.Tensor) and i.dtype == torch.bool for i in (args[1] or ())
            )
            no_size = name == "repeat_interleave" and kwargs.get("output_size") is None
            if name in self.SYNC or bool_index or no_size:
                self.found.append(str(func))
        return func(*args, **kwargs)


def paused_calls(det: HostReadDetector, obj, names) -> None:
    for n in names:
        f = getattr(obj, n)

        def wrapped(*a, _f=f, **k):
            det.paused = True
            try:
                return _f(*a, **k)
            finally:
                det.paused = False

        setattr(obj, n, wrapped)


@pytest.mark.parametrize("variant", ["hybrid_fcs", "hybrid", "beyondmimic"])
def test_captured_step_core_reads_nothing_on_the_host(variant):
    """The step core as it is captured on cuda (``_graph_mode``), op by op: no ``.item()``/``bool()``,
    no ``nonzero``/boolean indexing, no tensors made from host data — across resets, pushes and
    domain randomisation. The detector itself is checked to see a boolean mask index."""
    env = make_env(short_clip(frames=8), variant, num_envs=3, events__push_interval_s=(0.02, 0.04))
    env._graph_mode = True
    det = HostReadDetector()
    paused_calls(det, env.sim, ("step", "reset_masked"))
    dones = []
    with det:
        for _ in range(10):
            env._step_core(0.3 * torch.randn(3, env.num_actions))
            dones.append(env._out["dones"].clone())
    assert torch.stack(dones).any()
    assert not det.found, f"host reads in the captured step core: {sorted(set(det.found))}"
    with det:
        env.phase_s[env.phase_s > 0] = 0.0
    assert any("index_put" in f for f in det.found), det.found
