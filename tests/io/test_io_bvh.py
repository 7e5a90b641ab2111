"""BVH export round trips, checked with the independent PyPI reader ``bvhio`` (its own forward kinematics)."""
from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from core.io.bvh_export import (
    BvhExportError,
    euler_zxy_to_matrix,
    forward_kinematics,
    matrix_to_euler_zxy,
    positions_to_bvh,
)
from core.skeleton import SMPL22

bvhio = pytest.importorskip("bvhio")


def bvhio_world_positions(path, skeleton, scale=1.0):
    """Every frame's world joint positions as bvhio computes them, in our joint order, metres."""
    root = bvhio.readAsHierarchy(str(path))
    layout = root.layout()
    index = [skeleton.joint_names.index(j.Name) for j, _, _ in layout]
    first, last = root.getKeyframeRange()
    out = np.zeros((last - first + 1, skeleton.n_joints, 3))
    for f in range(first, last + 1):
        root.loadPose(f)
        for (joint, _, _), i in zip(layout, index, strict=True):
            out[f - first, i] = list(joint.PositionWorld)
    return out / scale


def smooth_random_local(n=90, seed=0, amplitude=0.8):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 30.0
    rotvec = np.zeros((n, SMPL22.n_joints, 3))
    for j in range(SMPL22.n_joints):
        for k in range(3):
            rotvec[:, j, k] = rng.normal(0, amplitude) * np.sin(2 * np.pi * rng.uniform(0.2, 1.5) * t
                                                                 + rng.uniform(0, 2 * np.pi))
    local = Rotation.from_rotvec(rotvec.reshape(-1, 3)).as_matrix().reshape(n, SMPL22.n_joints, 3, 3)
    root = np.stack([0.5 * np.sin(t), 0.9 + 0.05 * np.cos(3 * t), 0.8 * t], 1)
    return root, local


def smooth_random_motion(n=90, seed=0, amplitude=0.8):
    root, local = smooth_random_local(n, seed, amplitude)
    return forward_kinematics(root, local, SMPL22.rest_offsets, SMPL22)


def twisty_motion(n=120):
    """Large twists about every bone, straight limbs, and a knee and an elbow folding through 180 degrees."""
    t = np.arange(n) / 30.0
    offsets = SMPL22.rest_offsets
    kids = {p: [j for j, q in enumerate(SMPL22.parents) if q == p] for p in range(SMPL22.n_joints)}
    local = np.tile(np.eye(3), (n, SMPL22.n_joints, 1, 1))
    for j in range(SMPL22.n_joints):
        if len(kids[j]) != 1:
            continue
        axis = offsets[kids[j][0]] / np.linalg.norm(offsets[kids[j][0]])
        twist = np.radians(170.0) * np.sin(2 * np.pi * 0.7 * t + j)  # invisible in positions, moves descendants
        local[:, j] = Rotation.from_rotvec(axis[None] * twist[:, None]).as_matrix()
    fold = np.radians(np.linspace(0.0, 180.0, n))   # reaches an exact 180-degree fold at the last frame
    for name in ("left_knee", "right_elbow"):
        j = SMPL22.index(name)
        local[:, j] = Rotation.from_rotvec(np.array([1.0, 0.0, 0.0])[None] * fold[:, None]).as_matrix() @ local[:, j]
    # Near-straight limbs: tiny swings only.
    for name in ("right_knee", "left_elbow"):
        j = SMPL22.index(name)
        local[:, j] = Rotation.from_rotvec(np.array([1e-4, 0.0, 2e-4])[None] * np.sin(t)[:, None]).as_matrix()
    root = np.stack([np.zeros(n), 0.9 * np.ones(n), 0.01 * np.arange(n)], 1)
    local[:, 0] = Rotation.from_rotvec(np.array([0.0, 1.0, 0.0])[None] * (3.0 * t)[:, None]).as_matrix()
    return forward_kinematics(root, local, offsets, SMPL22)


def max_mm(a, b):
    return float(np.max(np.linalg.norm(a - b, axis=-1))) * 1000.0


def test_euler_zxy_inverse():
    r = Rotation.random(200, random_state=1).as_matrix()
    back = euler_zxy_to_matrix(matrix_to_euler_zxy(r))
    assert np.allclose(back, r, atol=1e-9)


@pytest.mark.parametrize("units", ["m", "cm"])
def test_round_trip_smooth_fk_motion(tmp_path, units):
    pos = smooth_random_motion()
    out = tmp_path / "dance.bvh"
    export = positions_to_bvh(pos, SMPL22, 30, out, units=units)
    scale = 100.0 if units == "cm" else 1.0
    read = bvhio_world_positions(out, SMPL22, scale)
    assert read.shape == pos.shape
    err = max_mm(read, pos)
    print(f"BVH round trip, smooth FK motion ({units}): max error {err:.4f} mm over {len(pos)} frames")
    assert err < 1.0
    assert export.max_error_m * 1000 < 1.0
    side = json.loads(export.sidecar_path.read_text())
    assert side["units"] == units and side["frames"] == len(pos) and side["fps"] == 30.0


def test_round_trip_twist_and_straight_limbs(tmp_path):
    pos = twisty_motion()
    out = tmp_path / "twist.bvh"
    positions_to_bvh(pos, SMPL22, 30, out)
    err = max_mm(bvhio_world_positions(out, SMPL22), pos)
    print(f"BVH round trip, twist/straight/folded limbs: max error {err:.4f} mm over {len(pos)} frames")
    assert err < 1.0


def test_varying_bone_lengths_error_reported_and_exact_option(tmp_path):
    pos = smooth_random_motion(seed=3)
    parents = np.array(SMPL22.parents)
    rng = np.random.default_rng(4)
    stretched = pos.copy()
    # Regrow the tree with each bone scaled per frame by up to +-4 % (as generated motion does).
    factor = 1.0 + 0.04 * np.sin(np.arange(len(pos))[:, None] * 0.3 + rng.uniform(0, 6, SMPL22.n_joints)[None])
    for j in range(1, SMPL22.n_joints):
        stretched[:, j] = stretched[:, parents[j]] + (pos[:, j] - pos[:, parents[j]]) * factor[:, j:j + 1]
    plain = positions_to_bvh(stretched, SMPL22, 30, tmp_path / "plain.bvh")
    err_plain = max_mm(bvhio_world_positions(tmp_path / "plain.bvh", SMPL22), stretched)
    exact = positions_to_bvh(stretched, SMPL22, 30, tmp_path / "exact.bvh", exact_positions=True)
    err_exact = max_mm(bvhio_world_positions(tmp_path / "exact.bvh", SMPL22), stretched)
    print(f"BVH varying bone lengths: fixed offsets {err_plain:.2f} mm (reported {plain.max_error_m * 1000:.2f} mm), "
          f"exact_positions {err_exact:.4f} mm")
    assert err_plain > 1.0                                   # directions only: lengths cannot match
    assert abs(err_plain - plain.max_error_m * 1000) < 0.1  # the report tells the truth
    assert err_exact < 1.0 and exact.max_error_m * 1000 < 1.0


def test_file_grammar_and_continuous_rotations(tmp_path):
    root, local = smooth_random_local(n=60, seed=5, amplitude=1.5)
    pos = forward_kinematics(root, local, SMPL22.rest_offsets, SMPL22)
    out = tmp_path / "g.bvh"
    positions_to_bvh(pos, SMPL22, 25, out)
    text = out.read_text()
    lines = text.splitlines()
    assert lines[0] == "HIERARCHY" and lines[1] == "ROOT pelvis"
    assert "#" not in text and "//" not in text
    assert text.count("JOINT ") == SMPL22.n_joints - 1
    assert text.count("End Site") == 5  # feet, head, wrists
    m = lines.index("MOTION")
    assert lines[m + 1] == "Frames: 60" and lines[m + 2].startswith("Frame Time: 0.04")
    values = np.loadtxt(lines[m + 3:])
    assert values.shape == (60, 6 + 3 * (SMPL22.n_joints - 1))
    # Unwrapped angles: no channel ever jumps by more than half a turn.
    angles = values[:, 3:].reshape(60, SMPL22.n_joints, 3)
    assert np.max(np.abs(np.diff(angles, axis=0))) < 180.0
    # No flips: each joint turns between frames at most a little more than the true motion does
    # (the shortest arc would flip by ~180 degrees where a limb folds past its rest direction).
    ours = euler_zxy_to_matrix(np.radians(angles))

    def step_deg(r):
        rel = np.swapaxes(r[1:], -1, -2) @ r[:-1]
        return np.degrees(np.arccos(np.clip((np.trace(rel, axis1=-2, axis2=-1) - 1) / 2, -1, 1)))

    assert np.max(step_deg(ours)) < np.max(step_deg(local)) + 20.0


def test_bad_input_is_named(tmp_path):
    with pytest.raises(BvhExportError, match="joints"):
        positions_to_bvh(np.zeros((5, 10, 3)), SMPL22, 30, tmp_path / "x.bvh")
    bad = smooth_random_motion(n=5)
    bad[2, 3, 1] = np.nan
    with pytest.raises(BvhExportError, match="NaN"):
        positions_to_bvh(bad, SMPL22, 30, tmp_path / "x.bvh")
    with pytest.raises(BvhExportError, match="units"):
        positions_to_bvh(smooth_random_motion(n=5), SMPL22, 30, tmp_path / "x.bvh", units="inch")
    assert not list(tmp_path.iterdir())
