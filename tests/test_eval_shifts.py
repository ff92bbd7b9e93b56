"""Named domain shifts (issue 18): each changes what it says and nothing else.

Model-level shifts are checked on the written MJCF against the nominal MjModel. Loop-level shifts
(latency, push, model) use a hand-built "reference replay" ONNX policy whose action is a fixed
linear map of the newest frame's ``q_ref`` term: its commands depend on the clip time only, never
on the robot's state, so a delayed / pushed rollout can be compared with the nominal one exactly.
"""

from __future__ import annotations

import json

import mujoco
import numpy as np
import onnx
import pytest
import torch
from onnx import TensorProto, helper

from hybridmimic_rl.control import centroidal_np, controller_inputs_mjc
from hybridmimic_rl.control.robot_model import KinematicRobotModel, state_from_qpos_qvel
from hybridmimic_rl.control.types import ControllerCommand
from hybridmimic_rl.eval import shifts as SH
from hybridmimic_rl.eval.deploy import ClipSampler, DeployCfg, observation_frame, run_deploy
from hybridmimic_rl.eval.deploy_io import controller_params
from hybridmimic_rl.motion import load_clip
from hybridmimic_rl.rl.export import export_checkpoint, load_metadata
from robots.t1 import constants as C

STEPS = 12  # policy steps of the loop-level tests (0.24 s, 120 physics steps)


def replay_onnx(meta: dict, path) -> str:
    """actions = W obs + b: q_cmd = q_ref(newest frame), u_ref = 0, w = 1 (contact), xdot_cmd = 0."""
    ob, act = meta["observation"], meta["action"]
    offsets, o = {}, 0
    for name, d in ob["frame_terms"]:
        offsets[name] = o
        o += d
    newest = (ob["history"] - 1) * ob["frame_dim"] + offsets["q_ref"]
    W = np.zeros((ob["dim"], act["dim"]), np.float32)
    b = np.zeros(act["dim"], np.float32)
    i = 0
    for name, d in act["layout"]:
        if name == "q_cmd":
            W[newest + np.arange(d), i + np.arange(d)] = 1.0 / np.asarray(act["joint_pos_scale"])
        if name == "w":
            b[i : i + d] = (1.0 - act["w_offset"]) / act["w_scale"]
        i += d
    graph = helper.make_graph(
        [helper.make_node("MatMul", ["obs", "W"], ["y"]), helper.make_node("Add", ["y", "b"], ["actions"])],
        "replay",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["batch", ob["dim"]])],
        [helper.make_tensor_value_info("actions", TensorProto.FLOAT, ["batch", act["dim"]])],
        [
            helper.make_tensor("W", TensorProto.FLOAT, W.shape, W.ravel()),
            helper.make_tensor("b", TensorProto.FLOAT, b.shape, b),
        ],
    )
    onnx.save(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 18)]), str(path))
    return str(path)


@pytest.fixture(scope="module")
def bundle(tmp_path_factory, tiny_checkpoint, sway_clip_path):
    d = tmp_path_factory.mktemp("shifts")
    clip_path = sway_clip_path
    _, meta_path = export_checkpoint(tiny_checkpoint, d / "exported")
    meta = load_metadata(meta_path)
    return replay_onnx(meta, d / "replay.onnx"), meta_path, meta, load_clip(clip_path), d


def deploy(bundle, **kw):
    onnx_path, meta_path, _, clip, _ = bundle
    return run_deploy(onnx_path, meta_path, clip, DeployCfg(steps=STEPS, record_physics=True, **kw))


# ------------------------------------------------------------------ names, seeds
def test_parse_and_validate_name_the_bad_value():
    assert SH.parse_shifts(["push", "engine"]) == ("engine", "push")  # canonical order
    assert SH.parse_shifts(["all"]) == SH.SHIFT_NAMES and SH.parse_shifts(["none"]) == ()
    with pytest.raises(SH.ShiftError, match="unknown shift 'engin'"):
        SH.parse_shifts(["engin"])
    with pytest.raises(SH.ShiftError, match="none cannot be combined"):
        SH.parse_shifts(["none", "robot"])
    with pytest.raises(SH.ShiftError, match="--shift model .* add the robot shift"):
        SH.ShiftCfg(names=("model",)).validate()
    with pytest.raises(SH.ShiftError, match="--shift model"):
        SH.ShiftCfg(names=("base", "model"), mass_scale=0.0).validate()
    SH.ShiftCfg(names=("base", "model")).validate()  # base's masses perturb the robot: fine
    assert SH.latency_steps(5.0, 20.0, 0.002) == list(range(3, 11))
    assert SH.latency_steps(5.0, 20.0, 0.001) == list(range(5, 21))
    with pytest.raises(SH.ShiftError, match="holds no multiple"):
        SH.latency_steps(5.0, 5.5, 0.002)


def test_samples_are_seeded_per_run_and_independent_per_shift():
    cfg = SH.ShiftCfg(names=SH.SHIFT_NAMES, seed=7)
    a, b = SH.sample_shifts(cfg, 0, 0.002, 10.0), SH.sample_shifts(cfg, 0, 0.002, 10.0)
    assert a == b and json.loads(json.dumps(a)) == a  # reproducible and JSON-able
    assert SH.sample_shifts(cfg, 1, 0.002, 10.0)["robot"] != a["robot"]
    only = SH.sample_shifts(SH.ShiftCfg(names=("robot",), seed=7), 0, 0.002, 10.0)
    assert only["robot"] == a["robot"]  # adding other shifts does not change this one's draw
    # base keeps the former PerturbCfg stream: default_rng(seed + run)
    g = np.random.default_rng(7)
    assert a["base"]["foot_friction"] == pytest.approx(g.uniform(0.8, 1.2))
    lat = a["latency"]  # engine is on: delays in 1 ms steps
    assert 5 <= lat["obs_delay_steps"] <= 20 and lat["obs_delay_ms"] == pytest.approx(lat["obs_delay_steps"])
    pushes = a["push"]["pushes"]
    t = [p["time_s"] for p in pushes]
    assert len(t) >= 3 and 1.0 <= t[0] <= 3.0 and all(1.0 <= d <= 3.0 for d in np.diff(t)) and t[-1] < 10.0
    assert all(np.all(np.abs(p["dqvel"]) <= cfg.push_vel) for p in pushes)
    assert a["rate"] == {"controller_hz": 350.0}
    kw = SH.deploy_overrides(a, 500.0)
    assert kw["controller_hz"] == 350.0 and kw["physics_dt"] == 0.001 and kw["model"] == "kinematic"
    assert SH.deploy_overrides({}, 500.0) == {"controller_hz": 500.0}


# ------------------------------------------------------------------ the MJCF shifts
FIELDS = (
    "body_mass",
    "body_inertia",
    "body_ipos",
    "body_pos",
    "geom_friction",
    "geom_solref",
    "geom_solimp",
    "geom_size",
    "dof_damping",
    "dof_frictionloss",
    "dof_armature",
    "actuator_gear",
    "actuator_ctrlrange",
    "jnt_range",
)
OPTS = ("timestep", "cone", "integrator", "solver", "iterations", "ls_iterations", "impratio")


def changed(m, m0, fields=FIELDS, opts=OPTS) -> set[str]:
    out = {f for f in fields if not np.allclose(getattr(m, f), getattr(m0, f), rtol=1e-9, atol=0)}
    return out | {o for o in opts if getattr(m.opt, o) != getattr(m0.opt, o)}


def shifted(tmp_path, samples):
    return mujoco.MjModel.from_xml_path(str(SH.shifted_mjcf(C.T1_XML, samples, tmp_path / "s.xml")))


def test_engine_changes_its_options_and_contact_parameters_only(tmp_path):
    m0 = mujoco.MjModel.from_xml_path(str(C.T1_XML))
    for run in range(3):
        s = SH.sample_shifts(SH.ShiftCfg(names=("engine",)), run, 0.002, 3.0)
        e, m = s["engine"], shifted(tmp_path, s)
        assert m.opt.timestep == 0.001 and m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
        assert (
            m0.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL and m0.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON
        )
        assert m.opt.integrator == getattr(mujoco.mjtIntegrator, "mjINT_" + e["integrator"].upper())
        assert m.opt.solver == getattr(mujoco.mjtSolver, "mjSOL_" + e["solver"].upper())
        assert (m.opt.iterations, m.opt.ls_iterations) == (100, 50) and m.opt.impratio == pytest.approx(
            e["impratio"], rel=1e-5
        )
        np.testing.assert_allclose(m.geom_solref, np.tile(e["solref"], (m.ngeom, 1)), rtol=1e-5)
        np.testing.assert_allclose(m.geom_solimp, np.tile(e["solimp"], (m.ngeom, 1)), rtol=1e-5)
        assert changed(m, m0) <= {"geom_solref", "geom_solimp", *OPTS}  # nothing of the robot


def test_robot_changes_masses_com_gear_damping_frictionloss_armature_only(tmp_path):
    m0 = mujoco.MjModel.from_xml_path(str(C.T1_XML))
    s = SH.sample_shifts(SH.ShiftCfg(names=("robot",), seed=3), 0, 0.002, 3.0)
    r, m = s["robot"], shifted(tmp_path, s)
    np.testing.assert_allclose(m.body_mass[1:], m0.body_mass[1:] * r["mass_scale"], rtol=1e-5)
    np.testing.assert_allclose(
        m.body_inertia[1:], m0.body_inertia[1:] * np.array(r["mass_scale"])[:, None], rtol=1e-5
    )
    assert all(0.9 <= x <= 1.1 for x in r["mass_scale"] + r["motor_strength"])
    np.testing.assert_allclose(m.body_ipos[1] - m0.body_ipos[1], r["trunk_com_offset"], atol=1e-6)
    np.testing.assert_array_equal(m.body_ipos[2:], m0.body_ipos[2:])
    np.testing.assert_allclose(m.actuator_gear[:, 0], r["motor_strength"], rtol=1e-5)
    np.testing.assert_allclose(m.dof_damping[6:], r["damping"], rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(
        m.dof_frictionloss[6:], m0.dof_frictionloss[6:] * r["frictionloss_scale"], rtol=1e-5
    )
    np.testing.assert_allclose(m.dof_armature[6:], m0.dof_armature[6:] * r["armature_scale"], rtol=1e-5)
    assert changed(m, m0) == {
        "body_mass",
        "body_inertia",
        "body_ipos",
        "actuator_gear",
        "dof_damping",
        "dof_frictionloss",
        "dof_armature",
    }
    # base + robot: the two mass scales multiply
    both = SH.sample_shifts(SH.ShiftCfg(names=("base", "robot"), seed=3), 0, 0.002, 3.0)
    mb = shifted(tmp_path, both)
    want = m0.body_mass[1:] * both["base"]["mass_scale"] * np.array(both["robot"]["mass_scale"])
    np.testing.assert_allclose(mb.body_mass[1:], want, rtol=1e-5)


def test_base_changes_foot_friction_and_masses_only(tmp_path):
    m0 = mujoco.MjModel.from_xml_path(str(C.T1_XML))
    s = SH.sample_shifts(
        SH.ShiftCfg(names=("base",), friction=(0.5, 0.6), mass_scale=0.1, seed=3), 2, 0.002, 3.0
    )
    p, m = s["base"], shifted(tmp_path, s)
    assert p["seed"] == 5 and 0.5 <= p["foot_friction"] <= 0.6
    np.testing.assert_allclose(m.body_mass[1:], m0.body_mass[1:] * np.array(p["mass_scale"]), rtol=1e-5)
    feet = [g for g in range(m.ngeom) if m0.body(m0.geom_bodyid[g]).name in C.FOOT_BODIES]
    fric = np.flatnonzero(m.geom_friction[:, 0] != m0.geom_friction[:, 0])
    assert sorted(fric) == sorted([*feet, m0.geom(C.FLOOR_GEOM).id])
    np.testing.assert_allclose(m.geom_friction[fric, 0], p["foot_friction"], rtol=1e-5)
    assert changed(m, m0) == {"body_mass", "body_inertia", "geom_friction"}


# ------------------------------------------------------------------ loop-level shifts
def test_latency_delays_actions_and_observations_by_exactly_the_sampled_steps(bundle):
    meta, clip = bundle[2], bundle[3]
    nominal = deploy(bundle)
    d_a, d_o = 7, 4  # physics steps (14 ms, 8 ms: values the latency shift draws at 500 Hz)
    late = deploy(bundle, action_delay_steps=d_a)
    qc, qc0 = late.physics["q_cmd"], nominal.physics["q_cmd"]
    np.testing.assert_array_equal(qc[d_a:], qc0[:-d_a])  # the command in effect, d_a steps later
    np.testing.assert_array_equal(qc[:d_a], np.repeat(qc0[:1], d_a, 0))  # before: the first command
    assert (
        np.abs(late.physics["qpos"] - nominal.physics["qpos"]).max() > 1e-6
    )  # and the robot moved otherwise
    blind = deploy(bundle, obs_delay_steps=d_o)  # state-independent commands: the same physics
    np.testing.assert_array_equal(blind.physics["qpos"], nominal.physics["qpos"])
    sampler, frame = ClipSampler(clip), meta["observation"]["frame_dim"]
    for k in range(1, STEPS):  # the newest frame at policy step k: the state d_o physics steps old
        s = k * 10 - d_o
        want = observation_frame(
            meta, sampler(0.02 * k), nominal.physics["qpos"][s], nominal.physics["qvel"][s]
        )
        np.testing.assert_allclose(blind.logs["obs"][k, -frame:], want, atol=1e-6)
        undelayed = observation_frame(
            meta, sampler(0.02 * k), nominal.physics["qpos"][k * 10], nominal.physics["qvel"][k * 10]
        )
        assert np.abs(blind.logs["obs"][k, -frame:] - undelayed).max() > 1e-6


def test_push_adds_exactly_the_sampled_velocity_at_its_time(bundle):
    nominal = deploy(bundle)
    dv = (0.3, -0.2, 0.1, 0.2, -0.3, 0.4)
    pushed = deploy(bundle, pushes=((0.1, dv),))
    s = 50  # the first physics step at or after t = 0.1 s
    assert pushed.pushes_applied == [(s, pytest.approx(0.1))]
    np.testing.assert_array_equal(pushed.physics["qvel"][:s], nominal.physics["qvel"][:s])
    np.testing.assert_allclose(
        pushed.physics["qvel"][s] - nominal.physics["qvel"][s], [*dv] + [0.0] * 23, atol=1e-12
    )


def test_model_shift_keeps_the_robot_perturbed_and_the_controller_nominal(bundle):
    _, _, meta, _, d = bundle
    s = SH.sample_shifts(SH.ShiftCfg(names=("robot", "model"), seed=1), 0, 0.002, 1.0)
    xml = SH.shifted_mjcf(C.T1_XML, s, d / "robot.xml")
    kw = SH.deploy_overrides(s, 500.0)
    assert kw["model"] == "kinematic" and kw["controller_model_path"] == str(C.T1_XML)
    res = deploy(bundle, model_path=xml, **kw)
    sim = mujoco.MjModel.from_xml_path(str(xml))
    np.testing.assert_allclose(
        sim.body_mass[1:],
        mujoco.MjModel.from_xml_path(str(C.T1_XML)).body_mass[1:] * s["robot"]["mass_scale"],
        rtol=1e-5,
    )
    km = KinematicRobotModel(C.T1_XML, dtype=torch.float64)  # the nominal robot
    data, params, ph = mujoco.MjData(sim), controller_params(meta), res.physics
    for t in (0, 37, 119):  # every physics step is a 500 Hz tick
        cmd = ControllerCommand.from_dict({k: v[t] for k, v in ph.items()})  # the command in effect
        nominal = km.controller_inputs(**state_from_qpos_qvel(ph["qpos"][t], ph["qvel"][t]))
        np.testing.assert_allclose(ph["u_ff"][t], centroidal_np(nominal, cmd, params).u_ff, atol=1e-8)
        data.qpos[:], data.qvel[:] = ph["qpos"][t], ph["qvel"][t]
        mujoco.mj_forward(sim, data)
        truth = controller_inputs_mjc(sim, data)  # what the simulated (perturbed) robot really is
        assert abs(truth.m - nominal.m) > 0.1
        assert np.abs(centroidal_np(truth, cmd, params).u_ff - ph["u_ff"][t]).max() > 1e-3
    # without the model shift, the controller reads the perturbed robot itself
    res2 = deploy(bundle, model_path=xml)
    data.qpos[:], data.qvel[:] = res2.physics["qpos"][37], res2.physics["qvel"][37]
    mujoco.mj_forward(sim, data)
    cmd = ControllerCommand.from_dict({k: v[37] for k, v in res2.physics.items()})
    want = centroidal_np(controller_inputs_mjc(sim, data), cmd, params).u_ff
    np.testing.assert_allclose(res2.physics["u_ff"][37], want, atol=1e-8)


def test_engine_and_rate_set_physics_and_controller_rates(bundle, tmp_path):
    s = SH.sample_shifts(SH.ShiftCfg(names=("engine", "rate")), 0, 0.002, 1.0)
    xml = SH.shifted_mjcf(C.T1_XML, s, tmp_path / "engine.xml")
    res = deploy(bundle, model_path=xml, **SH.deploy_overrides(s, 500.0))
    # 1 kHz physics under the same 50 Hz policy: 20 physics steps per policy step; controller at 350 Hz
    assert res.physics_dt == 0.001 and res.decimation == 20 and res.physics_steps == 20 * STEPS
    assert res.controller_ticks == round(350 * 0.02 * STEPS)
    s2 = SH.sample_shifts(SH.ShiftCfg(names=("engine",)), 0, 0.002, 1.0)
    res2 = deploy(bundle, model_path=xml, **SH.deploy_overrides(s2, 500.0))
    assert res2.controller_ticks == 10 * STEPS  # 500 Hz on a 1 kHz physics grid: every other step
    assert np.all(np.isfinite(res.physics["qpos"])) and res.base.pos[:, 2].min() > 0.5
