"""Augmentation (mirror, crops, rotation, loop tiling) and clip-name labels."""
from __future__ import annotations

import numpy as np
import pytest

from core.data.augment import (
    AugmentError,
    heading,
    is_cyclic,
    mirror,
    random_crop,
    random_mirror,
    random_rotate_y,
    rotate_y,
    tile_loop,
)
from core.data.labels import GENERIC, labels_for, normalise_name
from core.skeleton import SMPL22


def rest_pose() -> np.ndarray:
    rest = np.zeros((SMPL22.n_joints, 3))
    for j, p in enumerate(SMPL22.parents):
        rest[j] = SMPL22.rest_offsets[j] + (rest[p] if p >= 0 else np.array([0.0, 1.0, 0.0]))
    return rest


def random_motion(n=40, seed=0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    # An asymmetric pose (left arm raised) wiggling over time, so left and right bones differ.
    base = rest_pose()
    base[SMPL22.index("left_wrist")] += [0.0, 0.3, 0.0]
    return (base[None] + rng.normal(scale=0.02, size=(n, SMPL22.n_joints, 3))).astype(np.float32)


def test_mirror_twice_is_identity_and_swaps_bone_lengths():
    pos = random_motion()
    once = mirror(pos)
    assert np.allclose(mirror(once), pos)
    lengths, mirrored = SMPL22.bone_lengths(pos), SMPL22.bone_lengths(once)
    pairs = SMPL22.symmetric_bone_pairs
    assert pairs
    for left, right in pairs:
        assert np.allclose(mirrored[:, left], lengths[:, right], atol=1e-6)
        assert np.allclose(mirrored[:, right], lengths[:, left], atol=1e-6)
    with pytest.raises(AugmentError, match="joints"):
        mirror(pos[:, :10])


def test_random_augmentations_are_deterministic_for_a_generator():
    pos = random_motion(100)
    a = [random_crop(pos, 30, np.random.default_rng(7)) for _ in range(2)]
    assert a[0][1] == a[1][1] and np.array_equal(a[0][0], a[1][0]) and a[0][0].shape == (30, 22, 3)
    m = [random_mirror(pos, np.random.default_rng(3), p=0.5)[1] for _ in range(2)]
    assert m[0] == m[1]
    r = [random_rotate_y(pos, np.random.default_rng(5)) for _ in range(2)]
    assert r[0][1] == r[1][1] and np.allclose(r[0][0], r[1][0])
    with pytest.raises(AugmentError, match="does not fit"):
        random_crop(pos, 101, np.random.default_rng(0))


def test_rotation_about_y_keeps_heights_and_bone_lengths():
    pos = random_motion()
    rot = rotate_y(pos, 0.7)
    assert np.allclose(rot[..., 1], pos[..., 1], atol=1e-6)
    assert np.allclose(SMPL22.bone_lengths(rot), SMPL22.bone_lengths(pos), atol=1e-5)
    assert np.allclose(rot[0, 0, [0, 2]], pos[0, 0, [0, 2]], atol=1e-6)  # pivot: frame 0's root
    h0 = heading(rest_pose()[None])[0]
    assert abs(h0) < 0.05  # the SMPL rest pose faces +Z (its hips are a little uneven)
    assert heading(rotate_y(rest_pose()[None], 0.5))[0] - h0 == pytest.approx(0.5, abs=1e-6)


def test_tile_loop_continues_a_turning_walk():
    # One cycle: walk 1 m forward while turning 30 degrees; the last pose repeats the first (turned, moved).
    n = 31
    t = np.linspace(0, 1, n)
    rest = rest_pose()
    frames = []
    for s in t:
        angle = np.deg2rad(30) * s
        p = rotate_y(rest[None], angle, pivot=np.array([0.0, 0.0, 0.0]))[0]
        frames.append(p + np.array([0.0, 0.0, 1.0]) * s)
    cyc = np.array(frames, dtype=np.float32)
    assert is_cyclic(cyc) and not is_cyclic(random_motion(31))
    tiled = tile_loop(cyc, 100)
    assert tiled.shape == (100, 22, 3)
    assert np.allclose(tiled[:n], cyc)
    # Headings keep increasing by 30 degrees per cycle with no jump at the seams.
    h = np.unwrap(heading(tiled))
    step = np.diff(h)
    assert np.allclose(step, step[0], atol=1e-4)
    root_step = np.linalg.norm(np.diff(tiled[:, 0, [0, 2]], axis=0), axis=-1)
    assert root_step.max() < 2 * root_step.min() + 1e-3
    assert np.allclose(SMPL22.bone_lengths(tiled), SMPL22.bone_lengths(cyc[:1]), atol=1e-5)


@pytest.mark.parametrize("name, word", [
    ("humanoid3d_dance_a", "danc"), ("humanoid3d_dance_b", "danc"), ("humanoid3d_walk", "walk"),
    ("humanoid3d_run", "run"), ("humanoid3d_jump", "jump"), ("humanoid3d_kick", "kick"),
    ("humanoid3d_punch", "punch"), ("humanoid3d_spin", "spin"), ("humanoid3d_spinkick", "spinning kick"),
    ("humanoid3d_cartwheel", "cartwheel"), ("humanoid3d_crawl", "crawl"), ("humanoid3d_roll", "roll"),
    ("humanoid3d_backflip", "backflip"), ("humanoid3d_getup_facedown", "face down"),
    ("humanoid3d_getup_faceup", "back"), ("walker/turn_left0", "left"), ("walker/turn_right1", "right"),
    ("walker/0walk_forward", "forward"), ("mocap_climb_seq_2_joint_positions_f100-3110", "climb"),
    ("01_playground", "playground"),
])
def test_labels_for_known_clips(name, word):
    texts = labels_for(name)
    assert len(texts) >= 2 and len(set(texts)) == len(texts)
    assert word in texts[0]


def test_labels_fallback_and_mirroring():
    assert labels_for("zz_unknown_17") == GENERIC
    assert labels_for("") == GENERIC
    assert all("right" in t for t in labels_for("walker/turn_left1", mirrored=True))
    assert labels_for("humanoid3d_dance_a", mirrored=True) == labels_for("humanoid3d_dance_a")
    assert normalise_name("deepmimic/walker/0walk_forward.txt") == "walk_forward"


def test_tile_loop_fades_out_an_imperfect_seam_and_keeps_bones_rigid():
    n = 31
    t = np.linspace(0, 1, n)
    rest = rest_pose()
    wrist = SMPL22.index("left_wrist")
    frames = []
    for s in t:
        p = rest + np.array([0.0, 0.0, 1.0]) * s
        # The arm swings a little, ending 10 cm away from where it started: an imperfect loop.
        p[wrist] = p[SMPL22.parents[wrist]] + rotate_y((rest[wrist] - rest[SMPL22.parents[wrist]])[None, None],
                                                       0.4 * s, pivot=np.zeros(3))[0, 0]
        frames.append(p)
    cyc = np.array(frames, dtype=np.float32)
    tiled = tile_loop(cyc, 120)
    step = np.linalg.norm(np.diff(tiled[:, wrist], axis=0), axis=-1)
    assert step.max() < 2 * np.median(step)  # an unblended seam would jump 10 cm, 3x a frame's step
    assert np.allclose(SMPL22.bone_lengths(tiled), SMPL22.bone_lengths(cyc[:1]), atol=1e-5)
