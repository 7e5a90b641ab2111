"""Tempo augmentation (song and motion sped up together) and length-weighted sampling of the training dataset."""
from __future__ import annotations

import numpy as np
import pytest

from core.data.dataset import DatasetError, MotionMusicDataset, PairedExample, mel_frames_for, stretched_mel
from core.features.audio import AUDIO_FPS
from core.motion_repr import features_to_positions


def _clock_example(n=900):
    """A motion whose root x is its own time in seconds, and a mel whose frames hold their own time."""
    t = np.arange(n) / 30.0
    pos = np.zeros((n, 22, 3), np.float32)
    pos[:, :, 0] = t[:, None]
    pos[:, 1:, 1] = 1.0
    la = mel_frames_for(n) + 2
    mel = np.repeat((np.arange(la) / AUDIO_FPS).astype(np.float32)[:, None], 80, axis=1)
    return PairedExample(positions=pos, texts=["a waltz"], clip_name="clock", song_id="s", mel=mel)


def test_stretched_crops_keep_song_and_motion_on_one_clock():
    ds = MotionMusicDataset([_clock_example()], window=240, tempo_p=1.0, tempo_range=(0.8, 1.25),
                            samples_per_epoch=40)
    rates = []
    for i in range(len(ds)):
        item = ds[i]
        rate, start = item["tempo"], item["start"]
        rates.append(rate)
        pos = features_to_positions(item["motion"].numpy()[None].astype(np.float64))[0]
        motion_t = pos[:, 0, 0] + start / 30.0                       # recentred: add the crop's start back
        np.testing.assert_allclose(np.diff(motion_t), rate / 30.0, atol=1e-5)      # played `rate` times as fast
        music_t = item["music"].numpy()[:, 0]
        # music frame j of the crop plays at output time j / 31.25; it must hold song time start/30 + rate*j/31.25
        expect = start / 30.0 + rate * np.arange(len(music_t)) / AUDIO_FPS
        inside = expect < _clock_example().mel.shape[0] / AUDIO_FPS - 0.1
        np.testing.assert_allclose(music_t[inside], expect[inside], atol=1e-4)
    rates = np.array(rates)
    assert rates.min() >= 0.8 - 1e-9 and rates.max() <= 1.25 + 1e-9
    assert (rates < 0.95).any() and (rates > 1.05).any()


def test_tempo_leaves_text_only_examples_and_short_examples_alone():
    text_only = PairedExample(positions=np.zeros((300, 22, 3), np.float32), texts=["walk"], clip_name="w")
    ds = MotionMusicDataset([text_only], window=240, tempo_p=1.0, samples_per_epoch=5)
    assert all(ds[i]["tempo"] == 1.0 for i in range(5))
    short = _clock_example(n=250)                                    # room for rates up to 1.04 only
    ds = MotionMusicDataset([short], window=240, tempo_p=1.0, samples_per_epoch=20)
    assert max(ds[i]["tempo"] for i in range(20)) <= (250 - 1) / 239 + 1e-9


def test_stretched_mel_pads_past_the_song_with_silence():
    mel = np.zeros((10, 80), np.float32)
    out = stretched_mel(mel, 0, 240, 1.25)
    assert out.shape == (250, 80) and (out[:8] == 0).all() and (out[-1] == -100.0).all()


def test_frames_sampling_draws_examples_in_proportion_to_their_length():
    long = PairedExample(positions=np.zeros((2400, 22, 3), np.float32), texts=["a"], clip_name="long")
    short = PairedExample(positions=np.zeros((240, 22, 3), np.float32), texts=["b"], clip_name="short")
    ds = MotionMusicDataset([long, short], window=240, sampling="frames", samples_per_epoch=2000)
    share = np.mean([ds[i]["example"] == 0 for i in range(len(ds))])
    assert share == pytest.approx(2400 / 2640, abs=0.03)
    uniform = MotionMusicDataset([long, short], window=240, samples_per_epoch=100)
    assert np.mean([uniform[i]["example"] == 0 for i in range(100)]) == 0.5


def test_bad_augmentation_settings_are_refused():
    ex = _clock_example()
    with pytest.raises(DatasetError, match="tempo_range"):
        MotionMusicDataset([ex], tempo_range=(1.2, 1.5))
    with pytest.raises(DatasetError, match="tempo augmentation probability"):
        MotionMusicDataset([ex], tempo_p=2.0)
    with pytest.raises(DatasetError, match="sampling"):
        MotionMusicDataset([ex], sampling="weighted")


def test_style_balance_draws_rare_styles_more_often_and_keeps_unstyled_examples_share():
    def ex(n, style, name):
        return PairedExample(positions=np.zeros((n, 22, 3), np.float32), texts=["x"], clip_name=name,
                             warp_stats={"style": style} if style else {})
    items = [ex(2400, "waltz", "w1"), ex(2400, "waltz", "w2"), ex(600, "cha-cha", "c"), ex(600, None, "walk")]
    plain = MotionMusicDataset(items, window=240, sampling="frames", samples_per_epoch=10)
    sqrt = MotionMusicDataset(items, window=240, sampling="frames", style_balance=0.5, samples_per_epoch=10)
    full = MotionMusicDataset(items, window=240, sampling="frames", style_balance=1.0, samples_per_epoch=10)
    for ds in (plain, sqrt, full):
        w = np.diff(np.concatenate([[0.0], ds._cum_frames]))
        assert w[3] / w.sum() == pytest.approx(600 / 6000)          # the unstyled clip keeps its share
        assert w[0] == pytest.approx(w[1])                           # within a style, by length
    def share(ds):
        return np.diff(np.concatenate([[0.0], ds._cum_frames]))[2] / ds._cum_frames[-1]
    assert share(plain) == pytest.approx(0.1)
    assert share(sqrt) == pytest.approx(0.9 * 600 ** 0.5 / (600 ** 0.5 + 4800 ** 0.5))
    assert share(full) == pytest.approx(0.45)                        # every style alike
    with pytest.raises(DatasetError, match="style_balance"):
        MotionMusicDataset(items, style_balance=2.0)
