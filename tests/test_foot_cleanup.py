"""The contact-aware foot cleanup: feet held during contacts, bones kept, pins exact, swings left alone."""
from __future__ import annotations

import numpy as np
import pytest

from core.foot_cleanup import FootCleanupError, FootPlanting, contacts, leg_chains, plant_feet, two_bone_ik
from core.metrics.physical import foot_skating_ratio
from core.skeleton import SMPL22
from core.testing import rest_pose

LEFT_TOE = SMPL22.index("left_foot")


def _sliding(n: int = 30, slide_mps: float = 0.12) -> np.ndarray:
    """A standing body drifting along x at ``slide_mps`` with both toes on the floor: a foot that skates."""
    pose = rest_pose()
    pose[:, 1] -= pose[:, 1].min()                     # toes on the floor
    p = np.repeat(pose[None], n, axis=0).astype(np.float64)
    p[:, :, 0] += slide_mps * np.arange(n)[:, None] / 30.0
    return p


def test_a_foot_that_should_stand_is_held_where_it_stands():
    p = _sliding()
    assert contacts(p[:, LEFT_TOE], 30.0).all()
    q = plant_feet(p, SMPL22, 30.0)
    toe = q[:, LEFT_TOE]
    assert np.abs(np.diff(toe[:, [0, 2]], axis=0)).max() < 1e-4          # a tenth of a millimetre (the leg at full reach)
    # the body still travels; the legs bend to keep the feet, with every frame's bone lengths kept
    np.testing.assert_allclose(q[:, 0], p[:, 0])
    np.testing.assert_allclose(SMPL22.bone_lengths(q), SMPL22.bone_lengths(p), atol=1e-9)


def test_a_foot_that_travels_too_far_is_a_glide_and_is_kept():
    p = _sliding(n=90, slide_mps=0.5)                 # 1.5 m on the floor: no dancer stands through that
    np.testing.assert_array_equal(plant_feet(p, SMPL22, 30.0), p)


def test_a_swinging_foot_is_left_alone():
    p = _sliding(n=60)
    p[:, LEFT_TOE, 1] += 0.2                          # the left foot is in the air
    p[:, SMPL22.index("left_ankle"), 1] += 0.2
    q = plant_feet(p, SMPL22, 30.0)
    for j in (SMPL22.index("left_knee"), SMPL22.index("left_ankle"), LEFT_TOE):
        np.testing.assert_array_equal(q[:, j], p[:, j])


def test_pins_stay_exact_and_the_hold_fades_out_next_to_them():
    p = _sliding()
    pinned = np.zeros(p.shape[:2], dtype=bool)
    pinned[15] = True                                 # a whole-pose keyframe in the middle of the contact
    q = plant_feet(p, SMPL22, 30.0, pinned=pinned)
    np.testing.assert_array_equal(q[15], p[15])
    assert 0 < np.abs(q[14] - p[14]).max() < np.abs(q[2] - p[2]).max()


def test_the_cleanup_removes_the_skating_it_counts():
    p = _sliding(slide_mps=0.6)[:20]                  # 20 cm of skating at 0.6 m/s: within a contact's travel
    assert foot_skating_ratio(p, SMPL22, 30.0) > 0.5
    # too fast for a contact by default; held when the threshold allows it
    assert foot_skating_ratio(plant_feet(p, SMPL22, 30.0), SMPL22, 30.0) > 0.5
    assert foot_skating_ratio(plant_feet(p, SMPL22, 30.0, speed=1.0, max_travel=0.5), SMPL22, 30.0) == 0.0


def test_two_bone_ik_reaches_what_it_can_and_stretches_no_bone():
    hip = np.array([[0.0, 1.0, 0.0]] * 2)
    knee = np.array([[0.0, 0.55, 0.05]] * 2)
    ankle = np.array([[0.0, 0.1, 0.0]] * 2)
    target = np.array([[0.1, 0.2, 0.1], [0.0, -2.0, 0.0]])       # reachable; far out of reach
    k, a = two_bone_ik(hip, knee, ankle, target)
    np.testing.assert_allclose(a[0], target[0], atol=1e-9)
    for x, y, ref in ((k, hip, knee - hip), (a, k, ankle - knee)):
        np.testing.assert_allclose(np.linalg.norm(x - y, axis=-1), np.linalg.norm(ref, axis=-1), atol=1e-9)
    assert a[1, 1] > -2.0                              # pulled back onto the leg's reach


def test_bad_inputs_are_named():
    with pytest.raises(FootCleanupError, match="positions"):
        plant_feet(np.zeros((10, 5, 3)), SMPL22)
    with pytest.raises(FootCleanupError, match="NaN"):
        plant_feet(np.full((10, 22, 3), np.nan), SMPL22)
    with pytest.raises(FootCleanupError, match="pin mask"):
        plant_feet(np.zeros((10, 22, 3)), SMPL22, pinned=np.zeros((9, 22), bool))
    assert FootPlanting.for_skeleton(SMPL22).legs == leg_chains(SMPL22)
