"""Deploy-side kinematic robot model (pytorch-kinematics) against MuJoCo C as the reference.

References are MuJoCo's own functions (mj_jacSite, subtree_com / mj_subtreeVel, qfrc_bias with and
without qvel, cinert), on random states and on states of every built-in clip.  Tolerances (issue
19): Jacobians and CoM < 1e-5, gravity torques < 1e-4 relative to their size (max |error| / max
|g|), and the full bias H (gravity + Coriolis, computed) to the same 1e-4; float64 must also agree
to 1e-10 (which catches float32-parsed offsets, quirk 5 of the module).
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import pytorch_kinematics as pk
import torch

from hybridmimic_rl.control import CentroidalParams, ControllerCommand, centroidal_np, controller_inputs_mjc
from hybridmimic_rl.control.robot_model import KinematicRobotModel, state_from_qpos_qvel
from hybridmimic_rl.motion.library import BUILTIN_MOTIONS, load_motion
from hybridmimic_rl.sim.mjc import MjcBackend
from robots.t1.constants import FOOT_SITES, NUM_JOINTS, T1_XML

TOL = {"J": 1e-5, "com": 1e-5, "grav_rel": 1e-4, "H_rel": 1e-4}
TOL64 = 1e-10
DTYPES = [torch.float64, torch.float32]


@pytest.fixture(scope="module")
def mj():
    m = mujoco.MjModel.from_xml_path(str(T1_XML))
    return m, mujoco.MjData(m)


@pytest.fixture(scope="module", params=DTYPES, ids=["float64", "float32"])
def km(request):
    return KinematicRobotModel(dtype=request.param)


def _quat2mat(q: np.ndarray) -> np.ndarray:
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, q)
    return R.reshape(3, 3)


def random_states(m: mujoco.MjModel, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    qpos, qvel = np.zeros((n, m.nq)), rng.normal(0.0, 1.5, (n, m.nv))
    qpos[:, :3] = rng.normal(0.0, 1.0, (n, 3))
    quat = rng.normal(size=(n, 4))
    qpos[:, 3:7] = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    qpos[:, 7:] = rng.uniform(m.jnt_range[1:, 0], m.jnt_range[1:, 1], (n, NUM_JOINTS))
    return qpos, qvel


def clip_states(name: str, stride: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """qpos/qvel of a clip's frames (the deploy loop's initial_state convention)."""
    c = load_motion(name)
    idx = np.arange(0, c.num_frames, stride)
    qpos = np.concatenate([c.body_pos_w[idx, 0], c.body_quat_w[idx, 0], c.joint_pos[idx]], 1)
    w_b = np.stack([_quat2mat(c.body_quat_w[t, 0]).T @ c.body_ang_vel_w[t, 0] for t in idx])
    qvel = np.concatenate([c.body_lin_vel_w[idx, 0], w_b, c.joint_vel[idx]], 1)
    return qpos, qvel


def mujoco_reference(m: mujoco.MjModel, d: mujoco.MjData, qpos: np.ndarray, qvel: np.ndarray) -> dict:
    """Per state, from MuJoCo C only: J, sole pos, CoM, CoM vel, I_c (cinert), qfrc_bias (v, 0)."""
    n = len(qpos)
    out = {k: np.zeros((n, *s)) for k, s in (
        ("J", (2, 6, m.nv)), ("foot_pos", (2, 3)), ("com", (3,)), ("com_vel", (3,)), ("w_world", (3,)),
        ("I_c", (3, 3)), ("H", (m.nv,)), ("G", (m.nv,)),
    )}  # fmt: skip
    sites = [m.site(s).id for s in FOOT_SITES]
    for i in range(n):
        d.qpos[:], d.qvel[:] = qpos[i], qvel[i]
        mujoco.mj_forward(m, d)
        mujoco.mj_subtreeVel(m, d)
        for k, s in enumerate(sites):
            mujoco.mj_jacSite(m, d, out["J"][i, k, :3], out["J"][i, k, 3:], s)
            out["foot_pos"][i, k] = d.site_xpos[s]
        out["com"][i], out["com_vel"][i] = d.subtree_com[1], d.subtree_linvel[1]
        out["w_world"][i] = d.xmat[1].reshape(3, 3) @ d.qvel[3:6]
        ci = d.cinert[1:].sum(0)  # about subtree_com of the root = whole-body CoM
        out["I_c"][i] = [[ci[0], ci[3], ci[4]], [ci[3], ci[1], ci[5]], [ci[4], ci[5], ci[2]]]
        out["H"][i] = d.qfrc_bias
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        out["G"][i] = d.qfrc_bias
    return out


def check_against_mujoco(km: KinematicRobotModel, mj, qpos, qvel, what: str) -> dict[str, float]:
    m, d = mj
    ref = mujoco_reference(m, d, qpos, qvel)
    st = state_from_qpos_qvel(qpos, qvel)
    t = {k: v.double().numpy() for k, v in vars(km.compute(**st)).items()}
    g = km.compute(**st, coriolis=False).qfrc_bias.double().numpy()
    gmax, hmax = np.abs(ref["G"]).max(1), np.abs(ref["H"]).max(1)
    err = {
        "J": np.abs(t["foot_jac"] - ref["J"]).max(),
        "com": np.abs(t["com_pos"] - ref["com"]).max(),
        "foot_pos": np.abs(t["foot_pos"] - ref["foot_pos"]).max(),
        "com_vel": np.abs(t["com_vel"] - ref["com_vel"]).max(),
        "w_world": np.abs(t["base_ang_vel_w"] - ref["w_world"]).max(),
        "I_c": np.abs(t["inertia_com"] - ref["I_c"]).max(),
        "m": np.abs(t["total_mass"] - m.body_subtreemass[1]).max(),
        "grav_rel": (np.abs(g - ref["G"]).max(1) / gmax).max(),
        "H_rel": (np.abs(t["qfrc_bias"] - ref["H"]).max(1) / hmax).max(),
    }
    cor, e_h = np.abs(ref["H"] - ref["G"]).max(), np.abs(t["qfrc_bias"] - ref["H"]).max()
    e_g = np.abs(g - ref["H"]).max()
    print(
        f"\n[{what} {km.dtype}] n={len(qpos)} " + " ".join(f"{k}={v:.1e}" for k, v in err.items())
        + f" | Coriolis max {cor:.2f} N·m; H error {e_h:.1e} (gravity-only H: {e_g:.2f})"
    )  # fmt: skip
    limit = {k: TOL64 for k in err} if km.dtype == torch.float64 else {k: 1e-4 for k in err}
    limit.update({k: min(v, limit[k]) for k, v in TOL.items()})
    for k, v in err.items():
        assert v < limit[k], f"{what} ({km.dtype}): {k} error {v:.3e} >= {limit[k]:.0e}"
    return err


def test_random_states_match_mujoco(km, mj):
    qpos, qvel = random_states(mj[0], 40, seed=3)
    check_against_mujoco(km, mj, qpos, qvel, "random")


@pytest.mark.parametrize("clip", BUILTIN_MOTIONS)
def test_clip_states_match_mujoco(km, mj, clip):
    qpos, qvel = clip_states(clip)
    check_against_mujoco(km, mj, qpos, qvel, clip)


def test_batch_equals_single_and_numpy_path(mj):
    km = KinematicRobotModel(dtype=torch.float64)
    qpos, qvel = random_states(mj[0], 5, seed=8)
    batch = km.controller_inputs_torch(**state_from_qpos_qvel(qpos, qvel)).as_dict()
    for i in range(5):
        one = km.controller_inputs(**state_from_qpos_qvel(qpos[i], qvel[i])).as_dict()
        assert set(one) == {"J", "H", "r", "m", "I_c", "xdot"} and isinstance(one["m"], float)
        for k, v in one.items():
            np.testing.assert_allclose(v, batch[k][i].numpy(), rtol=0, atol=1e-12, err_msg=k)


def test_controller_inputs_equal_mujoco_ones(mj):
    """Same dict as control.controller_inputs_mjc (what eval/deploy.py feeds centroidal_np)."""
    m, d = mj
    km = KinematicRobotModel(dtype=torch.float64)
    qpos, qvel = clip_states("kick", stride=97)
    for i in range(len(qpos)):
        d.qpos[:], d.qvel[:] = qpos[i], qvel[i]
        mujoco.mj_forward(m, d)
        ref = controller_inputs_mjc(m, d).as_dict()
        got = km.controller_inputs(**state_from_qpos_qvel(d.qpos, d.qvel)).as_dict()
        for k in ref:
            np.testing.assert_allclose(got[k], ref[k], rtol=0, atol=1e-10, err_msg=k)


def test_unnormalised_quaternion_and_base_pos(mj):
    km = KinematicRobotModel(dtype=torch.float64)
    qpos, qvel = random_states(mj[0], 3, seed=5)
    st = state_from_qpos_qvel(qpos, qvel)
    a = km.compute(**st)
    b = km.compute(**dict(st, base_quat=1.7 * qpos[:, 3:7], base_pos=None))
    np.testing.assert_allclose(b.qfrc_bias.numpy(), a.qfrc_bias.numpy(), atol=1e-11)
    np.testing.assert_allclose(b.foot_jac.numpy(), a.foot_jac.numpy(), atol=1e-13)
    np.testing.assert_allclose(b.com_pos.numpy() + qpos[:, :3], a.com_pos.numpy(), atol=1e-13)


@pytest.mark.parametrize("dtype,tol_F,tol_u", [(torch.float64, 1e-10, 1e-9), (torch.float32, 1e-5, 1e-3)])
def test_centroidal_np_same_F_star_and_u_ff(mj, dtype, tol_F, tol_u):
    """centroidal_np fed with this model's terms vs with MuJoCo's, on walk and jump states."""
    m, d = mj
    km, params = KinematicRobotModel(dtype=dtype), CentroidalParams()
    rng = np.random.default_rng(2)
    for clip in ("walk", "jump"):
        c = load_motion(clip)
        qpos, qvel = clip_states(clip, stride=37)
        for i in range(len(qpos)):
            d.qpos[:], d.qvel[:] = qpos[i], qvel[i]
            mujoco.mj_forward(m, d)
            contact = c.contact[37 * i]
            cmd = ControllerCommand(xdot_cmd=rng.normal(0, 0.3, 6), u_ref=rng.normal(0, 3, NUM_JOINTS),
                                    w=np.where(contact > 0.5, 2.0, -2.0))  # fmt: skip
            ref = centroidal_np(controller_inputs_mjc(m, d), cmd, params)
            got = centroidal_np(km.controller_inputs(**state_from_qpos_qvel(d.qpos, d.qvel)), cmd, params)
            e_F = np.linalg.norm(got.F_star - ref.F_star) / np.linalg.norm(ref.F_star)
            assert e_F < tol_F, f"{clip}[{i}] {dtype}: F* relative error {e_F:.2e}"
            np.testing.assert_allclose(got.u_ff, ref.u_ff, rtol=0, atol=tol_u)
            np.testing.assert_allclose(got.xddot_cmd, ref.xddot_cmd, rtol=0, atol=tol_u)


def test_terms_match_the_mjc_backend_views(mj):
    """Field names, shapes and values equal the sim backend's views (float32 there)."""
    sim = MjcBackend(3)
    qpos, qvel = random_states(mj[0], 3, seed=9)
    sim.reset(torch.arange(3), torch.from_numpy(qpos).float(), torch.from_numpy(qvel).float())
    t = KinematicRobotModel(dtype=torch.float32).compute(**state_from_qpos_qvel(sim.qpos, sim.qvel))
    for name, val in vars(t).items():
        view = getattr(sim, name)
        assert val.shape == view.shape and val.dtype == view.dtype, name
        scale = max(1.0, float(view.abs().max()))
        assert float((val - view).abs().max()) < 2e-6 * scale, name


def test_errors(tmp_path):
    km = KinematicRobotModel(dtype=torch.float64)
    st = state_from_qpos_qvel(np.r_[0, 0, 0.7, 1, 0, 0, 0, np.zeros(NUM_JOINTS)], np.zeros(6 + NUM_JOINTS))
    with pytest.raises(ValueError, match=r"q_joint must have shape \(23,\), got \(22,\)"):
        km.controller_inputs(**dict(st, q_joint=np.zeros(22)))
    with pytest.raises(ValueError, match=r"base_quat must have shape \(2, 4\)"):
        km.compute(**dict(st, q_joint=np.zeros((2, NUM_JOINTS)), joint_vel=np.zeros((2, NUM_JOINTS))))
    with pytest.raises(ValueError, match="base_ang_vel contains NaN"):
        km.controller_inputs(**dict(st, base_ang_vel=np.array([0.0, np.nan, 0.0])))
    with pytest.raises(FileNotFoundError, match="MJCF file not found"):
        KinematicRobotModel(tmp_path / "none.xml")
    with pytest.raises(ValueError, match="dtype must be"):
        KinematicRobotModel(dtype=torch.float16)
    with pytest.raises(ValueError, match="no site named 'heel'"):
        KinematicRobotModel(foot_sites=("left_sole", "heel"))
    with pytest.raises(ValueError, match="differ from joint_names"):
        KinematicRobotModel(joint_names=("a", "b"))
    bad = tmp_path / "t1_joint_pos.xml"
    waist = 'name="Waist" class="waist"'
    bad.write_text(T1_XML.read_text().replace(waist, waist + ' pos="0 0 0.01"'))
    with pytest.raises(ValueError, match="joint 'Waist' has pos"):
        KinematicRobotModel(bad)
    bad.write_text(T1_XML.read_text().replace(waist, waist + ' ref="0.1"'))
    with pytest.raises(ValueError, match="joint 'Waist' has pos .* ref 0.1"):
        KinematicRobotModel(bad)


def test_pytorch_kinematics_quirks_need_the_workarounds():
    """With the pinned pytorch-kinematics the plain parser fails (quirk 2) and the patch is scoped."""
    xml = T1_XML.read_text()
    before = dict(pk.mjcf.JOINT_TYPE_MAP)
    with pytest.raises(KeyError):
        pk.build_chain_from_mjcf(xml, body="Trunk")
    KinematicRobotModel()
    assert dict(pk.mjcf.JOINT_TYPE_MAP) == before and all(
        isinstance(k, mujoco.mjtJoint) for k in pk.mjcf.JOINT_TYPE_MAP
    )
