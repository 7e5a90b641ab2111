"""The training dataset: crop shapes, music alignment, recentring, determinism and batching."""
from __future__ import annotations

import functools

import numpy as np
import pytest
import torch

from core.data.dataset import (
    DatasetError,
    MotionMusicDataset,
    PairedExample,
    collate,
    crop_mel,
    encode_texts,
    fit_normalizer,
    mel_frames_for,
    mel_start_for,
)
from core.features.audio import mel_window
from core.motion_repr import features_to_positions, floor_offset


def make_example(n=300, music=True, seed=0, texts=("a person dances", "someone performs a dance"), **kw):
    rng = np.random.default_rng(seed)
    pos = np.cumsum(rng.normal(scale=0.01, size=(n, 22, 3)), axis=0).astype(np.float32)
    pos[:, :, 0] += 5.0  # far from the origin, so recentring is visible
    pos[:, :, 2] -= 3.0
    mel = None
    if music:
        # Each mel frame holds its own index, so alignment can be read off the crop.
        la = mel_frames_for(n) + 1
        mel = np.repeat(np.arange(la, dtype=np.float32)[:, None], 80, axis=1)
    return PairedExample(positions=pos, texts=list(texts), clip_name=f"clip{seed}", song_id="s" if music else None,
                         mel=mel, **kw)


class FakeEncoder:
    """Token embeddings: one token per word, each the word's length, in 384 dims."""

    def __init__(self):
        self.calls = []

    def encode(self, texts):
        self.calls.append(list(texts))
        words = [t.split() for t in texts]
        L = max(len(w) for w in words)
        emb = torch.zeros(len(texts), L, 384)
        mask = torch.zeros(len(texts), L, dtype=torch.bool)
        for i, ws in enumerate(words):
            for j, w in enumerate(ws):
                emb[i, j] = len(w)
                mask[i, j] = True
        return emb, mask


def test_item_shapes_and_types():
    ds = MotionMusicDataset([make_example(), make_example(music=False, seed=1)], window=240)
    assert len(ds) == 2
    a, b = ds[0], ds[1]
    assert a["motion"].shape == (240, 66) and a["motion"].dtype == torch.float32
    assert a["music"].shape == (250, 80) and a["music"].dtype == torch.float32
    assert a["has_music"] and a["has_text"] and a["text"] in ("a person dances", "someone performs a dance")
    assert not b["has_music"] and torch.count_nonzero(b["music"]) == 0


def test_music_crop_is_aligned_with_the_motion_crop():
    ex = make_example(n=400)
    ds = MotionMusicDataset([ex], window=120, samples_per_epoch=20)
    for i in range(20):
        item = ds[i]
        f = item["start"]
        assert item["music"][0, 0].item() == round(f * 31.25 / 30)
        assert item["music"].shape[0] == mel_frames_for(120) == 125
    # Same frames as core.features.audio.mel_window on the song when the example starts on the mel grid.
    song_mel = np.random.default_rng(0).normal(size=(2000, 80)).astype(np.float32)
    start_s = 317 / 31.25
    ex_mel = song_mel[317:317 + mel_frames_for(400) + 1]
    for f in (0, 1, 7, 100, 279):
        assert np.array_equal(crop_mel(ex_mel, f, 120), mel_window(song_mel, start_s + f / 30, 120))
    assert mel_start_for(30) == 31


def test_the_floor_offset_keeps_the_height_and_is_a_copy_in_numpy_and_torch():
    root = np.array([[1.5, 0.9, -2.0], [0.0, 1.0, 3.0]])
    np.testing.assert_array_equal(floor_offset(root), [[1.5, 0.0, -2.0], [0.0, 0.0, 3.0]])
    p = np.arange(12.0).reshape(2, 2, 3)
    p -= floor_offset(p[0, 0])                   # in place against its own first root: the offset is a copy
    np.testing.assert_array_equal(p[0, 0], [0.0, 1.0, 0.0])
    t = torch.tensor(root)
    assert torch.equal(floor_offset(t), torch.tensor(floor_offset(root))) and t[0, 1] == 0.9


def test_crop_is_recentred_on_its_first_root():
    ex = make_example()
    ds = MotionMusicDataset([ex], window=64, samples_per_epoch=5)
    for i in range(5):
        item = ds[i]
        pos = features_to_positions(item["motion"].numpy().reshape(64, 66))
        assert np.allclose(pos[0, 0, [0, 2]], 0.0, atol=1e-6)
        f = item["start"]
        src = ex.positions[f:f + 64]
        assert np.allclose(pos[..., 1], src[..., 1], atol=1e-5)
        assert np.allclose(pos - pos[:, :1], src - src[:, :1], atol=1e-5)


def test_items_are_deterministic_for_a_seed():
    exs = [make_example(seed=s) for s in range(3)]
    a = MotionMusicDataset(exs, window=100, rng_seed=3, mirror_p=0.5, samples_per_epoch=12)
    b = MotionMusicDataset(exs, window=100, rng_seed=3, mirror_p=0.5, samples_per_epoch=12)
    c = MotionMusicDataset(exs, window=100, rng_seed=4, mirror_p=0.5, samples_per_epoch=12)
    starts_a = [a[i]["start"] for i in range(12)]
    assert starts_a == [b[i]["start"] for i in range(12)]
    assert all(torch.equal(a[i]["motion"], b[i]["motion"]) and a[i]["text"] == b[i]["text"] for i in range(12))
    assert starts_a != [c[i]["start"] for i in range(12)]
    a.set_epoch(1)
    assert starts_a != [a[i]["start"] for i in range(12)]


def test_short_examples_are_skipped_unless_they_loop():
    t = np.linspace(0, 1, 31)
    loop = np.repeat(make_example(n=1).positions, 31, axis=0) + (t[:, None, None] * np.array([0, 0, 1.0]))
    looping = PairedExample(positions=loop, texts=["a person walks"], clip_name="walk", loopable=True)
    short = make_example(n=50, seed=2)
    ds = MotionMusicDataset([looping, short, make_example()], window=100)
    assert len(ds.items) == 2 and ds.skipped and "clip2" in ds.skipped[0]
    item = ds[0]
    pos = features_to_positions(item["motion"].numpy())
    assert pos.shape == (100, 22, 3)
    with pytest.raises(DatasetError, match="long enough"):
        MotionMusicDataset([short], window=100)


def test_mirrored_crops_swap_left_and_right_in_captions():
    ex = make_example(texts=("a person walks and turns left",), music=False)
    ds = MotionMusicDataset([ex], window=64, mirror_p=1.0, samples_per_epoch=3)
    assert all(ds[i]["text"] == "a person walks and turns right" for i in range(3))


def test_collate_builds_the_training_batch_and_caches_text():
    exs = [make_example(seed=0), make_example(seed=1, music=False), make_example(seed=2, texts=())]
    ds = MotionMusicDataset(exs, window=96)
    enc = FakeEncoder()
    batch = collate([ds[i] for i in range(3)], text_encoder=enc)
    assert batch["motion"].shape == (3, 96, 66) and batch["music"].shape == (3, 100, 80)
    assert batch["has_music"].tolist() == [True, False, True]
    assert batch["has_text"].tolist() == [True, True, False]
    text, mask = batch["text"], batch["text_mask"]
    assert text.shape[0] == 3 and text.shape[2] == 384 and mask.shape == text.shape[:2] and mask.dtype == torch.bool
    n_words = len(batch["texts"][0].split())
    assert mask[0].sum() == n_words and text[0, 0, 0] == len(batch["texts"][0].split()[0])
    assert mask[2].tolist()[:1] == [True] and mask[2].sum() == 1 and torch.count_nonzero(text[2]) == 0
    calls = len(enc.calls)
    encode_texts(batch["texts"], enc)  # all cached: no new call
    assert len(enc.calls) == calls
    loader = torch.utils.data.DataLoader(ds, batch_size=2, collate_fn=functools.partial(collate, text_encoder=enc))
    assert next(iter(loader))["text"].shape[0] == 2
    without = collate([ds[0]])
    assert "text" not in without and without["texts"] == [ds[0]["text"]]


def test_fit_normalizer_over_recentred_windows():
    exs = [make_example(seed=s) for s in range(2)]
    norm = fit_normalizer(exs, window=100)
    assert norm.n_features == 66
    # Root XZ statistics come from recentred windows: near zero, not the examples' offsets (5, -3).
    assert abs(norm.mean[0]) < 1.0 and abs(norm.mean[2]) < 1.0
    ds = MotionMusicDataset(exs, window=100, normalizer=norm)
    item = ds[0]
    assert torch.allclose(item["motion_normalized"], torch.from_numpy(norm.normalize(item["motion"].numpy())))
    with pytest.raises(DatasetError, match="no examples"):
        fit_normalizer([])


def test_root_scale_replaces_only_the_roots_horizontal_std():
    exs = [make_example(seed=s) for s in range(2)]
    plain = fit_normalizer(exs, window=100)
    scaled = fit_normalizer(exs, window=100, root_scale=0.25)
    assert scaled.std[0] == scaled.std[2] == np.float32(0.25)
    np.testing.assert_array_equal(scaled.std[[1, *range(3, 66)]], plain.std[[1, *range(3, 66)]])
    np.testing.assert_array_equal(scaled.mean, plain.mean)
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(DatasetError, match="root_scale"):
            fit_normalizer(exs, window=100, root_scale=bad)
        with pytest.raises(DatasetError, match="joint_scale"):
            fit_normalizer(exs, window=100, joint_scale=bad)
    both = fit_normalizer(exs, window=100, root_scale=0.25, joint_scale=0.1)
    assert both.std[1] == plain.std[1] and np.all(both.std[3:] == np.float32(0.1))
