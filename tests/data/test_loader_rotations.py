"""Rotation helpers: conventions pinned by hand-computed cases, round trips by property tests."""
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from core.data import rotations as R

finite = st.floats(-3.0, 3.0, allow_nan=False)


def test_axis_rotation_is_right_handed():
    np.testing.assert_allclose(R.axis_rotation("z", np.pi / 2) @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(R.axis_rotation("x", np.pi / 2) @ [0, 1, 0], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(R.axis_rotation("y", np.pi / 2) @ [0, 0, 1], [1, 0, 0], atol=1e-12)


def test_euler_intrinsic_and_extrinsic_orders():
    a = np.deg2rad([90.0, 90.0, 0.0])
    intr = R.euler_to_matrix(a, "ZXY")
    np.testing.assert_allclose(intr, R.axis_rotation("z", a[0]) @ R.axis_rotation("x", a[1]), atol=1e-12)
    extr = R.euler_to_matrix(a, "ZXY", intrinsic=False)
    np.testing.assert_allclose(extr, R.axis_rotation("x", a[1]) @ R.axis_rotation("z", a[0]), atol=1e-12)
    np.testing.assert_allclose(R.euler_to_matrix([90.0], "x", degrees=True), R.axis_rotation("x", np.pi / 2))


def test_quaternion_matches_axis_angle():
    q = np.array([np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)])  # 90 degrees about z, (w, x, y, z)
    np.testing.assert_allclose(R.quat_to_matrix(q), R.axis_rotation("z", np.pi / 2), atol=1e-12)
    np.testing.assert_allclose(R.axis_angle_to_matrix([0, 0, np.pi / 2]), R.axis_rotation("z", np.pi / 2), atol=1e-12)
    np.testing.assert_allclose(R.axis_angle_to_matrix(np.zeros(3)), np.eye(3))


@settings(max_examples=60, deadline=None)
@given(st.tuples(finite, finite, finite))
def test_round_trips(v):
    aa = np.array(v)
    m = R.axis_angle_to_matrix(aa)
    np.testing.assert_allclose(m @ m.T, np.eye(3), atol=1e-9)
    np.testing.assert_allclose(R.axis_angle_to_matrix(R.matrix_to_axis_angle(m)), m, atol=1e-7)
    np.testing.assert_allclose(R.quat_to_matrix(R.matrix_to_quat(m)), m, atol=1e-7)
    q = R.axis_angle_to_quat(aa)
    np.testing.assert_allclose(R.quat_to_matrix(q), m, atol=1e-9)
    np.testing.assert_allclose(R.quat_to_matrix(R.quat_mul(q, q)), m @ m, atol=1e-9)


def test_slerp_halfway_and_shorter_arc():
    q0 = np.array([1.0, 0, 0, 0])
    q1 = R.axis_angle_to_quat([0, 0, np.pi / 2])
    mid = R.quat_slerp(q0, q1, 0.5)
    np.testing.assert_allclose(R.quat_to_axis_angle(mid), [0, 0, np.pi / 4], atol=1e-9)
    mid_neg = R.quat_slerp(q0, -q1, 0.5)  # same rotation with the other sign: still the short way
    np.testing.assert_allclose(R.quat_to_matrix(mid_neg), R.quat_to_matrix(mid), atol=1e-9)


def test_resampling_on_an_uneven_timeline():
    times = np.array([0.0, 0.1, 0.3])
    vals = np.array([[0.0], [1.0], [3.0]])
    np.testing.assert_allclose(R.resample_linear(times, vals, [0.05, 0.2, 0.3, 0.5])[:, 0], [0.5, 2.0, 3.0, 3.0])
    one = R.resample_linear(np.array([0.0]), np.array([[2.0]]), [0.0, 1.0])
    np.testing.assert_allclose(one[:, 0], [2.0, 2.0])
