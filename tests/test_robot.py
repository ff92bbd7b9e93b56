"""Model facts of robots/t1/t1.xml against constants.py and the reference description."""

import mujoco
import numpy as np
import pytest

from robots.t1 import constants as C

REF_XML = "/work/shared/reference/booster_t1/t1_reference.xml"


@pytest.fixture(scope="module")
def model():
    return mujoco.MjModel.from_xml_path(str(C.T1_XML))


def test_total_mass(model):
    total = model.body_mass[1:].sum()
    assert abs(total - 31.614) / 31.614 < 0.01
    assert abs(total - C.TOTAL_MASS) < 1e-3


def test_total_mass_matches_reference(model):
    import os

    if not os.path.exists(REF_XML):
        pytest.skip(f"reference model not present: {REF_XML}")
    ref = mujoco.MjModel.from_xml_path(REF_XML)
    assert model.body_mass[1:].sum() == pytest.approx(ref.body_mass[1:].sum(), rel=1e-6)


def test_sizes_and_joint_order(model):
    sizes = (model.nq, model.nv, model.nu, model.nbody - 1)
    assert sizes == (C.NUM_QPOS, C.NUM_DOF, C.NUM_JOINTS, len(C.BODY_NAMES))
    assert model.nu == 23
    hinge = mujoco.mjtJoint.mjJNT_HINGE
    hinges = [model.joint(j).name for j in range(model.njnt) if model.jnt_type[j] == hinge]
    assert tuple(hinges) == C.JOINT_NAMES
    assert tuple(model.body(b).name for b in range(1, model.nbody)) == C.BODY_NAMES


def test_actuators_are_motors_on_dofs_6_to_28(model):
    for a in range(model.nu):
        assert model.actuator(a).name == C.JOINT_NAMES[a]
        assert model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT
        assert model.actuator_gaintype[a] == mujoco.mjtGain.mjGAIN_FIXED
        assert model.actuator_gainprm[a, 0] == 1.0
        assert model.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_NONE
        jnt = model.actuator_trnid[a, 0]
        assert model.jnt_dofadr[jnt] == 6 + a
    np.testing.assert_array_equal(model.actuator_ctrlrange[:, 1], C.TORQUE_LIMIT)
    np.testing.assert_array_equal(model.actuator_ctrlrange[:, 0], -C.TORQUE_LIMIT)
    assert model.actuator_ctrllimited.all()


def test_sites_armature_and_home(model):
    for s in C.FOOT_SITES + C.HAND_SITES + (C.IMU_SITE,):
        assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, s) >= 0, s
    for b, s in zip(C.FOOT_BODIES, C.FOOT_SITES, strict=True):
        assert model.body(model.site(s).bodyid[0]).name == b
    np.testing.assert_allclose(model.dof_armature[6:], C.ARMATURE)
    np.testing.assert_allclose(model.key("home").qpos, C.DEFAULT_QPOS)
    assert model.opt.timestep == C.PHYSICS_DT
