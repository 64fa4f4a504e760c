import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from motionlap.toolkit.rotations import (axis_angle_to_matrix, euler_to_matrix, kabsch,
                                         matrix_to_euler, matrix_to_quat, matrix_to_rotvec,
                                         quat_slerp, quat_to_matrix, rotvec_to_matrix,
                                         swing_rotation)

ORDERS = ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"]
RANDOM = Rotation.random(500, random_state=7).as_matrix()


@pytest.mark.parametrize("order", ORDERS)
def test_euler_matches_scipy_intrinsic(order):
    angles = np.random.default_rng(1).uniform(-180, 180, (200, 3))
    angles[:, 1] /= 2.0
    ours = euler_to_matrix(angles, order)
    ref = Rotation.from_euler(order, angles, degrees=True).as_matrix()  # upper case: intrinsic
    assert np.abs(ours - ref).max() < 1e-12


@pytest.mark.parametrize("order", ORDERS)
def test_matrix_to_euler_inverts(order):
    back = euler_to_matrix(matrix_to_euler(RANDOM, order), order)
    assert np.abs(back - RANDOM).max() < 1e-10


@pytest.mark.parametrize("order", ORDERS)
def test_gimbal_lock_still_reproduces_the_rotation(order):
    angles = np.array([[30.0, 90.0, 10.0], [-50.0, -90.0, 75.0]])
    R = euler_to_matrix(angles, order)
    assert np.abs(euler_to_matrix(matrix_to_euler(R, order), order) - R).max() < 1e-7


def test_reference_picks_the_equivalent_triple_of_the_source():
    # past +-180 and on the other branch: both must come back exactly
    src = np.array([[190.0, 20.0, -200.0], [10.0, 170.0, 30.0]])
    R = euler_to_matrix(src, "ZYX")
    got = matrix_to_euler(R, "ZYX", reference=src)
    assert np.abs(got - src).max() < 1e-9
    # without the reference the canonical triple differs but means the same rotation
    canon = matrix_to_euler(R, "ZYX")
    assert np.abs(canon - src).max() > 1.0


def test_quaternions_roundtrip_and_scalar_first():
    q = matrix_to_quat(RANDOM)
    assert np.all(q[:, 0] >= 0)
    assert np.abs(quat_to_matrix(q) - RANDOM).max() < 1e-12
    z90 = matrix_to_quat(axis_angle_to_matrix([0, 0, 1], 90.0))
    assert np.allclose(z90, [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)])


def test_slerp_endpoints_and_midpoint():
    q0 = matrix_to_quat(np.eye(3))
    q1 = matrix_to_quat(axis_angle_to_matrix([0, 1, 0], 90.0))
    mid = quat_to_matrix(quat_slerp(q0, q1, 0.5))
    assert np.allclose(mid, axis_angle_to_matrix([0, 1, 0], 45.0))
    assert np.allclose(quat_slerp(q0, -q1, 1.0) * np.sign(quat_slerp(q0, -q1, 1.0)[0]), q1)


def test_kabsch_recovers_a_rotation_and_is_proper():
    rng = np.random.default_rng(3)
    pts = rng.normal(size=(20, 3))
    R = RANDOM[0]
    assert np.allclose(kabsch(pts, pts @ R.T + [1, 2, 3]), R)
    # a mirrored set must still give a rotation (det +1)
    Rm = kabsch(pts, pts * [-1, 1, 1])
    assert np.isclose(np.linalg.det(Rm), 1.0)


def test_swing_maps_directions_including_opposite():
    rng = np.random.default_rng(4)
    u = rng.normal(size=(100, 3))
    v = rng.normal(size=(100, 3))
    v[0] = -u[0]
    R = swing_rotation(u, v)
    un = u / np.linalg.norm(u, axis=1, keepdims=True)
    vn = v / np.linalg.norm(v, axis=1, keepdims=True)
    assert np.abs(np.einsum("nab,nb->na", R, un) - vn).max() < 1e-9
    assert np.allclose(np.linalg.det(R), 1.0)
    # swing is minimal: the axis is perpendicular to both
    assert np.allclose(swing_rotation(np.array([0, 0, 1.0]), np.array([0, 0, 2.0])), np.eye(3))


def test_rotation_vectors_match_scipy_and_roundtrip():
    rng = np.random.default_rng(5)
    r = rng.normal(size=(50, 3))
    r *= (rng.uniform(0, np.pi, 50) / np.linalg.norm(r, axis=1))[:, None]  # angles in [0, pi)
    r[0] = 0.0                                                              # the identity
    R = rotvec_to_matrix(r)
    assert np.allclose(R, Rotation.from_rotvec(r).as_matrix())
    assert np.allclose(matrix_to_rotvec(R), r)
    assert np.allclose(rotvec_to_matrix(np.zeros(3)), np.eye(3))


def test_swing_of_one_pair_of_opposite_vectors():
    """Unbatched opposite vectors (the fuzzer found a shape error there)."""
    for u in ([0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.3, -0.4, 0.2]):
        u = np.array(u)
        R = swing_rotation(u, -u)
        assert R.shape == (3, 3) and np.allclose(R @ u, -u) and np.isclose(np.linalg.det(R), 1)
