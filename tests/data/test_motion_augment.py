"""The augmentations of motion without music each do what they say: a mirror swaps the sides, a speed change
plays the motion faster, a heading turn turns it, another body has other bones and keeps its feet on the floor."""
from __future__ import annotations

import numpy as np
import pytest

from core.data.augment import BODY_PARTS, AugmentError, scale_body
from core.data.dataset import MotionMusicDataset, PairedExample
from core.motion_repr import features_to_positions
from core.skeleton import SMPL22
from core.testing import rest_pose

LEFT_FOOT, RIGHT_FOOT = SMPL22.index("left_foot"), SMPL22.index("right_foot")


def walking(n: int = 200, speed: float = 0.02) -> np.ndarray:
    """A rest pose gliding along +Z at ``speed`` m a frame, its left foot lifting on a cycle (so the sides differ),
    its feet on the floor otherwise."""
    pos = np.repeat(rest_pose()[None], n, axis=0).astype(np.float64)
    pos[..., 1] -= pos[0, :, 1].min()                       # the feet on the floor
    pos[..., 2] += speed * np.arange(n)[:, None]
    lift = 0.1 * np.clip(np.sin(np.arange(n) / 5.0), 0, None)
    pos[:, LEFT_FOOT, 1] += lift
    return pos.astype(np.float32)


def dataset(**kw) -> MotionMusicDataset:
    ex = [PairedExample(positions=walking(), texts=[], clip_name="walk", warp_stats={"source": "test"})]
    return MotionMusicDataset(ex, window=64, rng_seed=3, samples_per_epoch=8, **kw)


def crop(ds, i=0) -> np.ndarray:
    return features_to_positions(ds[i]["motion"].numpy().astype(np.float64))


def test_a_mirrored_crops_left_foot_is_the_originals_right_foot_mirrored():
    plain, mirrored = crop(dataset(mirror_p=0.0)), crop(dataset(mirror_p=1.0))
    flip = np.array([-1.0, 1.0, 1.0])
    np.testing.assert_allclose(mirrored[:, LEFT_FOOT], plain[:, RIGHT_FOOT] * flip, atol=1e-5)
    np.testing.assert_allclose(mirrored[:, RIGHT_FOOT], plain[:, LEFT_FOOT] * flip, atol=1e-5)


def test_a_speed_change_of_a_motion_without_music_plays_it_that_much_faster():
    # without tempo_without_music a music-free crop keeps its speed, as the diffusion model's data always did
    assert dataset(tempo_p=1.0, tempo_range=(0.8, 1.25))[0]["tempo"] == 1.0
    ds = dataset(tempo_p=1.0, tempo_range=(0.8, 1.25), tempo_without_music=True)
    rates = [ds[i]["tempo"] for i in range(8)]
    assert all(0.8 <= r <= 1.25 for r in rates) and len({round(r, 6) for r in rates}) > 1
    for i, rate in enumerate(rates):
        root = crop(ds, i)[:, 0]
        np.testing.assert_allclose(np.diff(root[:, 2]), 0.02 * rate, atol=1e-5)


def test_a_heading_turn_turns_the_whole_crop_about_the_vertical():
    plain, turned = crop(dataset()), crop(dataset(rotate_p=1.0))
    np.testing.assert_allclose(turned[..., 1], plain[..., 1], atol=1e-5)            # heights kept
    np.testing.assert_allclose(np.linalg.norm(turned[..., [0, 2]], axis=-1),        # about frame 0's root
                               np.linalg.norm(plain[..., [0, 2]], axis=-1), atol=1e-5)
    travel = turned[-1, 0] - turned[0, 0]
    assert abs(np.arctan2(travel[0], travel[2])) > 1e-3                             # no longer along +Z


def bone_ratio(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return SMPL22.bone_lengths(b) / SMPL22.bone_lengths(a)


def test_another_body_scales_each_part_and_keeps_the_feet_on_the_floor():
    p = walking(40).astype(np.float64)
    out = scale_body(p, height=1.08, parts={"legs": 1.04, "arms": 0.96}).astype(np.float64)
    ratio = bone_ratio(p, out)                                                      # (frames, bones)
    for k, (_, child) in enumerate(SMPL22.bones):
        part = next(name for name, joints in BODY_PARTS.items() if SMPL22.joint_names[child] in joints)
        expect = 1.08 * {"legs": 1.04, "arms": 0.96, "trunk": 1.0}[part]
        np.testing.assert_allclose(ratio[:, k], expect, rtol=1e-4)
    standing = p[:, RIGHT_FOOT, 1] < 1e-6
    np.testing.assert_allclose(out[standing, RIGHT_FOOT, 1], 0.0, atol=1e-5)        # still on the floor
    np.testing.assert_allclose(out[-1, 0, 2] - out[0, 0, 2], (p[-1, 0, 2] - p[0, 0, 2]) * 1.08 * 1.04, rtol=1e-4)
    with pytest.raises(AugmentError, match="unknown body part"):
        scale_body(p, parts={"tail": 1.1})


def test_the_dataset_draws_other_bodies_within_its_range_both_sides_alike():
    ds = dataset(body_p=1.0, body_range=(0.9, 1.1), part_jitter=0.05)
    plain = dataset()
    for i in range(6):                        # the same crops as without the augmentation, other bodies
        ratio = np.median(bone_ratio(crop(plain, i), crop(ds, i)), axis=0)
        assert np.all((ratio > 0.9 * 0.95 - 1e-4) & (ratio < 1.1 * 1.05 + 1e-4))
        for left, right in SMPL22.symmetric_bone_pairs:
            assert ratio[left] == pytest.approx(ratio[right], rel=1e-4)
