"""Random training pin masks: each kind pins what its name says; seeded; the share pinned follows p."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from core.diffusion.pin_masks import KINDS, slot_mask, training_pin_mask


def _many(kind, n=120, j=22, count=200):
    rng = np.random.default_rng(0)
    return [slot_mask(n, j, rng, kind) for _ in range(count)]


def test_keyframes_and_sparse_pin_whole_poses():
    for kind in ("keyframes", "sparse"):
        for m in _many(kind):
            rows = m.any(axis=1)
            assert rows.any() and (m[rows].all(axis=1)).all()
            assert not m.all()


def test_keyframes_are_evenly_spaced():
    for m in _many("keyframes"):
        frames = np.flatnonzero(m.any(axis=1))
        gaps = np.diff(frames[:-1]) if len(frames) > 2 else np.diff(frames)
        if len(gaps) > 1:
            assert len(set(gaps.tolist())) == 1 and 4 <= gaps[0] <= 60


def test_seed_pins_a_prefix_sometimes_with_a_suffix():
    with_suffix = 0
    for m in _many("seed"):
        rows = m.any(axis=1)
        assert rows[0] and m[rows].all()
        first_free = int(np.argmin(rows))
        assert first_free > 0
        with_suffix += bool(rows[first_free:].any())
    assert 20 < with_suffix < 120


def test_joint_and_root_tracks_pin_columns():
    for m in _many("root"):
        assert m[:, 0].any() and not m[:, 1:].any()
    rooted = 0
    for m in _many("joints"):
        cols = np.flatnonzero(m.any(axis=0))
        assert 1 <= len(cols) <= 7 and (cols > 0).any()
        rooted += bool(m[:, 0].any())
    assert 50 < rooted < 150


def test_training_masks_are_seeded_per_channel_triples_and_follow_p():
    a = training_pin_mask(64, 66, 48, 0.5, torch.Generator().manual_seed(3))
    b = training_pin_mask(64, 66, 48, 0.5, torch.Generator().manual_seed(3))
    assert torch.equal(a, b) and a.shape == (64, 66, 48)
    assert torch.equal(a[:, 0::3], a[:, 1::3]) and torch.equal(a[:, 0::3], a[:, 2::3])
    share = a.flatten(1).any(1).float().mean().item()
    assert 0.3 < share < 0.7
    assert not training_pin_mask(8, 66, 48, 0.0, torch.Generator().manual_seed(3)).any()


def test_bad_arguments_name_the_problem():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="unknown pin-mask kind"):
        slot_mask(10, 22, rng, "everything")
    with pytest.raises(ValueError, match="at least one frame"):
        slot_mask(0, 22, rng)
    assert set(KINDS) == {"keyframes", "seed", "sparse", "joints", "root"}
