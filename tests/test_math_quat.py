"""The torch quaternion helpers and their numpy twins agree, and both agree with SciPy."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from hybridmimic_rl.math import quat as QT
from hybridmimic_rl.math import quat_np as QN


def random_quats(n: int, seed: int) -> np.ndarray:
    q = Rotation.random(n, random_state=seed).as_quat()[:, [3, 0, 1, 2]]  # scipy xyzw -> wxyz
    return q * np.where(np.arange(n) % 2 == 0, 1.0, -1.0)[:, None]  # both signs of the double cover


@pytest.fixture(scope="module")
def data():
    rng = np.random.default_rng(3)
    return random_quats(64, 1), random_quats(64, 2), rng.normal(size=(64, 3))


def t(x):
    return torch.as_tensor(x, dtype=torch.float64)


def test_twins_agree(data):
    a, b, v = data
    pairs = {
        "quat_conj": (a,),
        "quat_mul": (a, b),
        "quat_apply": (a, v),
        "quat_apply_inverse": (a, v),
        "quat_to_matrix": (a,),
        "rot6d": (a,),
        "yaw_quat": (a,),
        "quat_error_magnitude": (a, b),
        "normalize": (3.0 * a,),
        "projected_gravity": (a,),
    }
    for name, args in pairs.items():
        want = getattr(QT, name)(*map(t, args)).numpy()
        np.testing.assert_allclose(getattr(QN, name)(*args), want, atol=1e-12, err_msg=name)
    e = np.random.default_rng(4).uniform(-1, 1, (3, 16))
    want = QT.quat_from_euler_xyz(*map(t, e)).numpy()
    np.testing.assert_allclose(QN.quat_from_euler_xyz(*e), want, atol=1e-12)


def test_against_scipy(data):
    a, b, v = data
    ra, rb = Rotation.from_quat(a[:, [1, 2, 3, 0]]), Rotation.from_quat(b[:, [1, 2, 3, 0]])
    np.testing.assert_allclose(QN.quat_apply(a, v), ra.apply(v), atol=1e-12)
    np.testing.assert_allclose(QN.quat_to_matrix(a), ra.as_matrix(), atol=1e-12)
    prod = QN.quat_mul(a, b)
    r_prod = Rotation.from_quat(prod[:, [1, 2, 3, 0]])
    np.testing.assert_allclose(r_prod.as_matrix(), (ra * rb).as_matrix(), atol=1e-12)
    np.testing.assert_allclose(QN.quat_error_magnitude(a, b), (rb.inv() * ra).magnitude(), atol=1e-9)
    np.testing.assert_allclose(QN.quat_log(a), ra.as_rotvec(), atol=1e-9)
    np.testing.assert_allclose(QN.quat_to_matrix(QN.quat_exp(ra.as_rotvec())), ra.as_matrix(), atol=1e-12)
    back = QN.matrix_to_quat(ra.as_matrix())
    np.testing.assert_allclose(np.abs(np.sum(back * a, axis=-1)), 1.0, atol=1e-12)  # same rotation, w >= 0
    assert (back[:, 0] >= 0).all()
    yaw = Rotation.from_quat(QN.yaw_quat(a)[:, [1, 2, 3, 0]]).as_euler("ZYX")
    np.testing.assert_allclose(yaw[:, 1:], 0.0, atol=1e-12)
    np.testing.assert_allclose(np.cos(yaw[:, 0]), np.cos(ra.as_euler("ZYX")[:, 0]), atol=1e-9)
