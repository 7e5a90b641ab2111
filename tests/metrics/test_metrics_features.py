"""Kinetic and geometric (AIST++ manual) features on constructed motions with known values."""
from __future__ import annotations

import numpy as np
import pytest
from metric_motions import still, translating

from core.metrics import MetricError, geometric_features, kinetic_features, to_smpl24
from core.metrics.geometric import FEATURES, HUMERUS_LENGTH
from core.metrics.kinetic import smpl22_view
from core.skeleton import SMPL22, SMPL24


def _feature_index(kind, joints):
    return next(i for i, (k, j, _, _) in enumerate(FEATURES) if k == kind and j == joints)


FAST = [i for i, (kind, _, _, _) in enumerate(FEATURES) if kind == "fast"]
ROOT_FAST = _feature_index("fast", ("root",))
BODY_HORIZONTAL = _feature_index("angle", ("neck", "root", "zero", "y_unit"))


def test_kinetic_shapes_per_skeleton():
    assert kinetic_features(still(10, SMPL24)).shape == (72,)
    assert kinetic_features(still(10, SMPL22)).shape == (66,)


def test_still_pose_has_zero_kinetic_features():
    np.testing.assert_array_equal(kinetic_features(still(20)), np.zeros(72))


def test_constant_velocity_gives_its_squared_speed_and_no_expenditure():
    fps = 30.0
    v = np.array([0.6, -0.8, 1.2])  # m/s
    f = kinetic_features(translating(40, v / fps), fps).reshape(24, 3)
    np.testing.assert_allclose(f[:, 0], v[0] ** 2 + v[2] ** 2)  # horizontal, m^2/s^2
    np.testing.assert_allclose(f[:, 1], v[1] ** 2)              # vertical, m^2/s^2
    np.testing.assert_allclose(f[:, 2], 0.0, atol=1e-9)         # energy expenditure, m/s^2


def test_constant_acceleration_gives_its_magnitude_as_expenditure():
    fps, g = 30.0, 9.81
    t = np.arange(30) / fps
    p = still(30)
    p[..., 1] -= 0.5 * g * t[:, None] ** 2
    np.testing.assert_allclose(kinetic_features(p, fps).reshape(24, 3)[:, 2], g, rtol=1e-9)


def test_sliding_window_by_hand_on_three_frames():
    # One joint at x = 0, 1, 3 (fps 1): window-averaged velocity 1.5 at both frames, one acceleration of 1.
    p = np.zeros((3, 1, 3))
    p[:, 0, 0] = [0.0, 1.0, 3.0]
    np.testing.assert_allclose(kinetic_features(p, fps=1.0), [2.25, 0.0, 1.0])


def test_kinetic_features_ignore_a_constant_offset():
    rng = np.random.default_rng(0)
    p = still(25) + rng.normal(scale=0.05, size=(25, 24, 3))
    np.testing.assert_allclose(kinetic_features(p + [3.0, 1.0, -2.0]), kinetic_features(p), atol=1e-9)


def test_smpl22_view_drops_the_hands():
    p = still(5, SMPL24)
    np.testing.assert_array_equal(smpl22_view(p, SMPL24), p[:, :22])
    assert kinetic_features(smpl22_view(p, SMPL24)).shape == (66,)


def test_kinetic_needs_three_frames():
    with pytest.raises(MetricError, match="at least 3"):
        kinetic_features(still(2))


def test_geometric_features_are_32_fractions():
    rng = np.random.default_rng(1)
    f = geometric_features(still(30) + rng.normal(scale=0.03, size=(30, 24, 3)))
    assert f.shape == (32,) and ((f >= 0) & (f <= 1)).all()


def test_still_upright_pose_has_no_motion_features():
    f = geometric_features(still(10))
    assert f[FAST].sum() == 0
    assert f[BODY_HORIZONTAL] == 0  # the spine is vertical


def test_lying_body_sets_the_horizontal_body_feature():
    rot = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # 90 degrees about X
    f = geometric_features(still(5) @ rot.T)
    assert f[BODY_HORIZONTAL] == 1.0


def test_fast_translation_uses_the_reference_1_over_120_s_frame_time():
    step = 0.01  # m per frame: above 2.5 * hl / 120 s^-1 = 5.3 mm, whatever the motion's fps
    assert step > 2.5 * HUMERUS_LENGTH / 120
    f = geometric_features(translating(12, [step, 0, 0]))
    np.testing.assert_array_equal(f[FAST], 1.0)
    assert f[ROOT_FAST] == 1.0
    moving = [i for i, (k, _, _, _) in enumerate(FEATURES) if k in ("move", "nmove")]
    np.testing.assert_array_equal(f[moving], 0.0)  # a rigid translation moves no joint relative to another
    slow = geometric_features(translating(12, [step, 0, 0]), time_per_frame=1 / 30)  # 0.3 m/s is not fast
    np.testing.assert_array_equal(slow[FAST], 0.0)


def test_smpl22_maps_hands_to_wrists():
    p24 = still(6, SMPL24)
    p22 = p24[:, :22]
    mapped = to_smpl24(p22, SMPL22)
    np.testing.assert_array_equal(mapped[:, 22], p22[:, SMPL22.index("left_wrist")])
    np.testing.assert_array_equal(mapped[:, 23], p22[:, SMPL22.index("right_wrist")])
    rng = np.random.default_rng(2)
    moving = p24 + rng.normal(scale=0.02, size=p24.shape)
    np.testing.assert_array_equal(geometric_features(moving[:, :22], SMPL22), geometric_features(moving, SMPL24))


def test_geometric_rejects_other_skeletons():
    from core.skeleton import Skeleton
    stick = Skeleton("stick", ("a", "b"), (-1, 0))
    with pytest.raises(MetricError, match="SMPL"):
        geometric_features(np.zeros((4, 2, 3)), stick)
