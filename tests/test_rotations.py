import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from formats import rotations as rot

ORDERS = ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"]


def random_quats(n, seed=0):
    return Rotation.random(n, random_state=seed).as_quat(scalar_first=True)


def same_rotation(a, b, atol=1e-9):
    return np.allclose(np.abs(np.sum(a * b, axis=-1)), 1.0, atol=atol)


def test_few_and_many_quaternions_multiply_alike():
    """A live frame's few quaternions take the one-einsum path, a take's many the
    component formula: both are scipy's product and cross, and turns about an axis are
    scipy's rotation vectors."""
    for n in (1, 3, 40, 500):
        a, b = random_quats(n, 4), random_quats(n, 5)
        ref = (Rotation.from_quat(a, scalar_first=True) * Rotation.from_quat(b, scalar_first=True))
        assert same_rotation(rot.mul(a, b), ref.as_quat(scalar_first=True))
        u, v = np.random.default_rng(n).normal(size=(2, n, 3))
        np.testing.assert_allclose(rot._cross(u, v), np.cross(u, v), atol=1e-12)
        axis = np.array([0.0, 0.6, -0.8])
        angles = np.linspace(-3.0, 3.0, n)
        assert same_rotation(rot.about(axis, angles), Rotation.from_rotvec(axis * angles[:, None]).as_quat(scalar_first=True))


def test_mul_and_apply_match_scipy():
    a, b = random_quats(50, 1), random_quats(50, 2)
    ra = Rotation.from_quat(a, scalar_first=True)
    rb = Rotation.from_quat(b, scalar_first=True)
    assert same_rotation(rot.mul(a, b), (ra * rb).as_quat(scalar_first=True))
    v = np.random.default_rng(3).normal(size=(50, 3))
    np.testing.assert_allclose(rot.apply(a, v), ra.apply(v), atol=1e-12)
    np.testing.assert_allclose(rot.to_matrix(a), ra.as_matrix(), atol=1e-12)
    assert same_rotation(rot.from_matrix(ra.as_matrix()), a)


def test_vectorised_over_any_leading_shape():
    q = random_quats(24, 4).reshape(2, 3, 4, 4)
    v = np.ones((2, 3, 4, 3))
    out = rot.apply(q, v)
    assert out.shape == (2, 3, 4, 3)
    np.testing.assert_allclose(out.reshape(-1, 3), rot.apply(q.reshape(-1, 4), v.reshape(-1, 3)))
    assert rot.to_matrix(q).shape == (2, 3, 4, 3, 3)
    assert rot.to_euler(q, "ZXY").shape == (2, 3, 4, 3)
    assert rot.log(q).shape == (2, 3, 4, 3)


@pytest.mark.parametrize("order", ORDERS)
def test_euler_intrinsic_orders_match_scipy(order):
    angles = np.random.default_rng(5).uniform(-180, 180, (200, 3))
    q = rot.from_euler(angles, order, degrees=True)
    assert same_rotation(q, Rotation.from_euler(order, angles, degrees=True).as_quat(scalar_first=True))
    back = rot.from_euler(rot.to_euler(q, order, degrees=True), order, degrees=True)
    assert same_rotation(back, q)


def test_bvh_channel_order_is_matrix_product():
    # Zrotation Xrotation Yrotation means R = Rz @ Rx @ Ry (column vectors)
    z, x, y = 30.0, -40.0, 75.0
    q = rot.from_euler([z, x, y], "ZXY", degrees=True)
    rz, rx, ry = (Rotation.from_euler(a, v, degrees=True).as_matrix() for a, v in (("z", z), ("x", x), ("y", y)))
    np.testing.assert_allclose(rot.to_matrix(q), rz @ rx @ ry, atol=1e-12)


def test_partial_euler_orders():
    q = rot.from_euler(np.array([[20.0, 10.0]]), "ZX", degrees=True)
    assert same_rotation(q, Rotation.from_euler("ZX", [[20.0, 10.0]], degrees=True).as_quat(scalar_first=True))


@settings(max_examples=200, deadline=None)
@given(arrays(np.float64, 3, elements=st.floats(-3.0, 3.0)))
def test_log_exp_round_trip(v):
    q = rot.exp(v)
    assert np.isclose(np.linalg.norm(q), 1.0)
    assert same_rotation(rot.exp(rot.log(q)), q)
    assert np.isclose(rot.angle(q), Rotation.from_rotvec(v).magnitude(), atol=1e-9)


def test_slerp_endpoints_midpoint_and_shortest_arc():
    a = rot.from_euler([0.0, 0.0, 0.0], "XYZ")
    b = rot.from_euler([0.0, np.pi / 2, 0.0], "XYZ")
    assert same_rotation(rot.slerp(a, b, 0.0), a)
    assert same_rotation(rot.slerp(a, b, 1.0), b)
    mid = rot.slerp(a, -b, 0.5)  # -b is the same rotation: still the short way
    assert np.isclose(np.degrees(rot.angle(mid)), 45.0)


def test_continuous_removes_sign_flips():
    q = random_quats(1, 7)[0]
    seq = np.array([q, -q, q, -q, -q])
    out = rot.continuous(seq)
    assert np.all(np.sum(out[1:] * out[:-1], axis=-1) > 0)
    assert same_rotation(out, seq)


def test_swing_twist_recomposes_and_twist_is_about_axis():
    q = random_quats(100, 8)
    axis = np.array([1.0, 0.0, 0.0])
    swing, twist = rot.swing_twist(q, axis)
    assert same_rotation(rot.mul(swing, twist), q)
    np.testing.assert_allclose(twist[:, 2:], 0.0, atol=1e-12)
    # the swing moves the axis but has no component about it
    assert np.allclose(np.sum(swing[:, 1:] * axis, axis=-1), 0.0, atol=1e-12)


def test_between_maps_direction():
    u = np.random.default_rng(9).normal(size=(20, 3))
    v = np.random.default_rng(10).normal(size=(20, 3))
    q = rot.between(u, v)
    got = rot.apply(q, u / np.linalg.norm(u, axis=-1, keepdims=True))
    np.testing.assert_allclose(got, v / np.linalg.norm(v, axis=-1, keepdims=True), atol=1e-12)
    opposite = rot.between(np.array([1.0, 0, 0]), np.array([-1.0, 0, 0]))
    np.testing.assert_allclose(rot.apply(opposite, [1.0, 0, 0]), [-1.0, 0, 0], atol=1e-12)


def test_inverse_is_exact_for_nearly_unit_quaternions():
    q = np.array([0.70710680, 0.0, 0.0, -0.70710690])  # eight decimals, as .anim stores it
    np.testing.assert_allclose(rot.mul(q, rot.inverse(q)), rot.IDENTITY, atol=1e-15)


def test_between_is_the_shortest_arc_for_any_lengths_and_opposite_directions():
    rng = np.random.default_rng(7)
    u = rng.normal(size=(200, 3)) * rng.uniform(0.1, 50, (200, 1))  # not unit
    v = rng.normal(size=(200, 3)) * rng.uniform(0.1, 50, (200, 1))
    v[:20] = -u[:20] * 3.0  # exactly opposite
    v[20:25] = u[20:25] * 0.5  # the same direction
    q = rot.between(u, v)
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-12)
    unit = lambda a: a / np.linalg.norm(a, axis=-1, keepdims=True)  # noqa: E731
    np.testing.assert_allclose(Rotation.from_quat(q[:, [1, 2, 3, 0]]).apply(unit(u)), unit(v), atol=1e-9)
    angle = np.arccos(np.clip(np.sum(unit(u) * unit(v), -1), -1, 1))
    np.testing.assert_allclose(Rotation.from_quat(q[:, [1, 2, 3, 0]]).magnitude(), angle, atol=1e-7)
    axis = Rotation.from_quat(q[:20][:, [1, 2, 3, 0]]).as_rotvec()
    np.testing.assert_allclose(np.sum(axis * u[:20], -1), 0.0, atol=1e-7)  # half turns about a perpendicular
