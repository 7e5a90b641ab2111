"""PFC, foot skating, bone-length consistency and symmetry on constructed motions."""
from __future__ import annotations

import numpy as np
import pytest
from metric_motions import still

from core.metrics import MetricError, bone_length_consistency, foot_skating_ratio, pfc, symmetry_error
from core.skeleton import SMPL22, SMPL24

FPS = 30.0
L_FEET = [SMPL24.index("left_ankle"), SMPL24.index("left_foot")]
R_FEET = [SMPL24.index("right_ankle"), SMPL24.index("right_foot")]
TOES = [SMPL24.index("left_foot"), SMPL24.index("right_foot")]


def _symmetric_pose(skeleton=SMPL24):
    p = still(1, skeleton)
    return ((p + skeleton.mirror_positions(p)) / 2)[0]


def _rigid(pose, n=40):
    """The pose turning about Y and drifting: a rigid motion."""
    out = []
    for i in range(n):
        a = 0.1 * i
        rot = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
        out.append(pose @ rot.T + [0.02 * i, 0.0, -0.01 * i])
    return np.stack(out)


def test_rigid_symmetric_motion_has_no_bone_or_symmetry_error():
    for sk in (SMPL22, SMPL24):
        m = _rigid(_symmetric_pose(sk))
        bl = bone_length_consistency(m, sk)
        assert bl["mean"] == pytest.approx(0, abs=1e-12) and bl["max"] == pytest.approx(0, abs=1e-12)
        assert symmetry_error(m, sk) == pytest.approx(0, abs=1e-12)


def test_a_stretching_bone_shows_its_std_in_metres():
    m = _rigid(_symmetric_pose(), 40)
    wrist, elbow = SMPL24.index("left_wrist"), SMPL24.index("left_elbow")
    forearm = m[:, wrist] - m[:, elbow]
    unit = forearm / np.linalg.norm(forearm, axis=-1, keepdims=True)
    stretch = np.where(np.arange(40) % 2 == 0, 0.05, -0.05)  # +-5 cm: std 5 cm
    shift = unit * stretch[:, None]
    m[:, [wrist, SMPL24.index("left_hand")]] += shift[:, None]
    bl = bone_length_consistency(m, SMPL24)
    assert bl["max"] == pytest.approx(0.05)
    assert bl["mean"] == pytest.approx(0.05 / len(SMPL24.bones))
    # Half the frames the left forearm is 5 cm longer, half 5 cm shorter than the right one.
    assert symmetry_error(m, SMPL24) == pytest.approx(0.05 / len(SMPL24.symmetric_bone_pairs))


def _body_on_floor(n, toe_height=0.02):
    p = still(n)
    return p - [0.0, p[0, TOES, 1].min() - toe_height, 0.0]


def test_planted_sliding_feet_skate_every_frame():
    m = _body_on_floor(30)
    m[..., 0] += (np.arange(30) * 1.0 / FPS)[:, None]  # 1 m/s, feet 2 cm above the floor
    assert foot_skating_ratio(m, SMPL24, FPS) == 1.0


def test_still_or_lifted_feet_do_not_skate():
    m = _body_on_floor(30)
    assert foot_skating_ratio(m, SMPL24, FPS) == 0.0
    lifted = _body_on_floor(30, toe_height=0.2)
    lifted[..., 0] += (np.arange(30) * 1.0 / FPS)[:, None]
    assert foot_skating_ratio(lifted, SMPL24, FPS) == 0.0
    slow = _body_on_floor(30)
    slow[..., 0] += (np.arange(30) * 0.3 / FPS)[:, None]  # 0.3 m/s is below the 0.5 m/s threshold
    assert foot_skating_ratio(slow, SMPL24, FPS) == 0.0


def test_one_skating_foot_counts_half_the_time():
    m = _body_on_floor(31)
    left = SMPL24.index("left_foot")
    m[15:, left, 0] += np.arange(16) * 1.0 / FPS  # the left toe starts sliding at frame 15
    # Transitions 15..29 of 0..29 skate (the zero-padded 5-frame average is 0.6 m/s at the edges).
    assert foot_skating_ratio(m, SMPL24, FPS) == pytest.approx(0.5)


def _circling_root(n=60, radius=0.5, omega=2.0):
    """Uniform circular motion of the root: constant |acceleration|, no vertical component."""
    t = np.arange(n) / FPS
    p = still(n)
    p[:, 0] = np.stack([radius * np.cos(omega * t), np.zeros(n), radius * np.sin(omega * t)], axis=1)
    return p


def test_pfc_with_constant_root_acceleration_is_the_product_of_foot_speeds():
    m = _circling_root()
    dl, dr = 0.01, 0.02  # metres per frame
    k = np.arange(m.shape[0])[:, None]
    m[:, L_FEET, 0] = k * [dl, 2 * dl]  # per side the slower of ankle and toe counts
    m[:, R_FEET, 2] = k * [3 * dr, dr]
    assert pfc(m, SMPL24, FPS) == pytest.approx(dl * dr * 10000)


def test_pfc_is_zero_with_planted_feet_or_a_falling_root():
    m = _circling_root()
    assert pfc(m, SMPL24, FPS) == pytest.approx(0.0)
    falling = still(30)
    t = np.arange(30) / FPS
    falling[:, 0, 1] -= 0.5 * 9.81 * t ** 2  # downward acceleration is clamped to 0 by EDGE
    falling[:, L_FEET + R_FEET, 0] += 0.01 * np.arange(30)[:, None]
    assert pfc(falling, SMPL24, FPS) == 0.0


def test_physical_input_errors():
    with pytest.raises(MetricError, match="joints but the skeleton has"):
        pfc(still(10, SMPL22), SMPL24)
    with pytest.raises(MetricError, match="at least 3"):
        pfc(still(2), SMPL24)
