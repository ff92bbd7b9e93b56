"""Solver iteration / line-search caps: counted per world-substep, cleared, never printed.

mujoco_warp prints one line per world and substep whose solver stops at ``opt.iterations`` (or a
line search at ``opt.ls_iterations``); a GPU training log was 94 % such lines. The backends count
them instead (``solver_caps``) and the env logs the per-step sums. Hand-made reference: the T1
model with ``iterations="1" ls_iterations="1"`` stops at the cap, unconverged, in substeps of a world
standing on the floor, never in a world in the air (no constraint rows there); with the model's own
caps a standing robot converges (no caps). Both backends use mujoco_warp's condition: the cap
reached *without* convergence (``sim.mjc.solver_capped`` reads it from MuJoCo C's solver stats)."""

from __future__ import annotations

import re

import numpy as np
import pytest
import torch

from hybridmimic_rl.sim import make_backend
from hybridmimic_rl.sim.mjc import solver_capped
from robots.t1 import constants as C
from robots.t1.constants import T1_XML


def capped_model(tmp_path, iterations: int, ls_iterations: int):
    text = T1_XML.read_text()
    new, n = re.subn(r'iterations="\d+" ls_iterations="\d+"',
                     f'iterations="{iterations}" ls_iterations="{ls_iterations}"', text)  # fmt: skip
    assert n == 1, "robots/t1/t1.xml: the <option> line with iterations / ls_iterations moved"
    path = tmp_path / f"t1_it{iterations}_ls{ls_iterations}.xml"
    path.write_text(new)
    return path


def two_worlds():
    """World 0 stands on the floor (contacts: the solver works), world 1 is 1 m in the air."""
    q = np.tile(C.DEFAULT_QPOS, (2, 1))
    q[1, 2] += 1.0
    return q, np.zeros((2, 29))


@pytest.mark.parametrize("backend", ["mjc", "warp"])
def test_caps_are_counted_per_world_substep(tmp_path, backend, capfd):
    b = make_backend(backend, 2, device="cpu", model_path=capped_model(tmp_path, 1, 1))
    q, v = two_worlds()
    b.reset([0, 1], q, v)
    b.solver_caps.zero_()
    b.step(5)
    caps = b.solver_caps.clone()
    assert caps.shape == (2, len(b.solver_cap_kinds)) and caps.dtype == torch.int32
    assert b.solver_cap_kinds[0] == "iterations"
    assert 1 <= caps[0, 0] <= 5, f"standing world, 1 solver iteration: capped substeps out of 5, got {caps}"
    assert torch.all(caps[1] == 0), f"a world in the air has no constraint rows to solve, got {caps}"
    b.step(3)  # counts accumulate until the caller zeroes them
    assert caps[0, 0] <= b.solver_caps[0, 0] <= caps[0, 0] + 3
    if backend == "warp":
        assert int(b.d.overflow.numpy()[0]) == 0, "the cap bits must be cleared after every step2"
        b.check()  # no SimOverflowError: a solver cap is not a buffer overflow
    out = capfd.readouterr()
    assert "iterations limit reached" not in out.out + out.err, "no printed line per solver cap"


def test_generous_caps_count_nothing():
    b = make_backend("mjc", 2, device="cpu")  # the model's own 10 / 20 iterations
    q, v = two_worlds()
    b.reset([0, 1], q, v)
    b.solver_caps.zero_()
    b.step(10)
    assert torch.all(b.solver_caps == 0), b.solver_caps


def test_mjc_cap_condition_against_the_solver_stats(tmp_path):
    """``solver_capped`` on MuJoCo C directly: 1 iteration on a standing robot is unconverged
    (MuJoCo's own stats: improvement and gradient far above the tolerance), 100 iterations converge."""
    import mujoco

    for iterations, expect in ((1, True), (100, False)):
        m = mujoco.MjModel.from_xml_path(str(capped_model(tmp_path, iterations, 50)))
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, 0)
        mujoco.mj_step(m, d)
        last = d.solver[int(d.solver_niter[0]) - 1]
        converged = last.improvement < m.opt.tolerance or last.gradient < m.opt.tolerance
        assert converged != expect and solver_capped(m, d) is expect
