"""Rhythm on the motion's frame grid: beat and bar coordinates, tempo, pulse, chroma, and the stretch."""
from __future__ import annotations

import numpy as np
import pytest

from core.features.audio import log_mel
from core.features.rhythm import (
    BEAT,
    CHROMA,
    FEATURE_NAMES,
    RHYTHM_DIM,
    TRACK_DIM,
    RhythmError,
    beat_coordinate,
    chroma,
    estimate_bars,
    resample_track,
    rhythm_at,
    rhythm_track,
    rhythm_window,
    track_from_mel,
)

SR = 16000
CH = {name: i for i, name in enumerate(FEATURE_NAMES)}


def _clicks(bpm: float, seconds: float, accent_every: int = 0, phase: int = 0):
    """A click track (and its beats); with ``accent_every`` a loud 60 Hz thump on every n-th beat from ``phase``."""
    y = np.zeros(int(seconds * SR), np.float32)
    beats = np.arange(0.0, seconds - 0.1, 60.0 / bpm)
    t = np.arange(int(0.02 * SR)) / SR
    for k, b in enumerate(beats):
        i = int(b * SR)
        y[i:i + t.size] += 0.3 * np.sin(2 * np.pi * 1000 * t)
        if accent_every and k % accent_every == phase:
            y[i:i + t.size * 4] += 0.8 * np.sin(2 * np.pi * 60 * np.arange(t.size * 4) / SR)
    return y, beats


def test_beat_coordinate_counts_beats_and_extends_past_the_ends():
    beats = np.array([1.0, 1.5, 2.0, 3.0])
    c = beat_coordinate([1.0, 1.25, 2.0, 2.5, 3.0, 0.5, 3.5], beats)
    np.testing.assert_allclose(c, [0.0, 0.5, 2.0, 2.5, 3.0, -1.0, 3.5])
    assert np.isnan(beat_coordinate([1.0], [1.0])).all()


def test_tempo_channel_and_pulse_follow_the_beats_and_the_stretch():
    y, beats = _clicks(135.0, 12.0)
    track = rhythm_track(y, SR, beats)
    assert track.shape == (int(12.0 * 30) + 1, TRACK_DIM)
    w = rhythm_window(track, 2.0, 150, 30.0)
    assert w.shape == (150, RHYTHM_DIM)
    assert 120 * 2 ** w[:, CH["tempo"]].mean() == pytest.approx(135.0, rel=1e-3)
    assert np.hypot(w[:, CH["beat_sin"]], w[:, CH["beat_cos"]]) == pytest.approx(1.0)
    # the pulse peaks on the frames nearest the beats
    frames_at_beats = np.round((beats[(beats >= 2.0) & (beats < 7.0)] - 2.0) * 30).astype(int)
    assert w[frames_at_beats, CH["beat_pulse"]].min() > 0.6
    assert np.median(w[:, CH["beat_pulse"]]) < 0.2
    # heard 1.25x as fast, the same song has 1.25x the tempo
    fast = rhythm_window(track, 2.0, 150, 30.0, rate=1.25)
    assert 120 * 2 ** fast[:, CH["tempo"]].mean() == pytest.approx(135.0 * 1.25, rel=1e-3)
    # a frame-by-frame rate (tempo lock) gives the same as a constant one
    np.testing.assert_allclose(rhythm_at(track, 2.0 + np.arange(150) * 1.25 / 30, np.full(150, 1.25)), fast)


def test_without_beats_the_beat_channels_are_zero():
    y = (0.1 * np.random.default_rng(0).standard_normal(SR * 4)).astype(np.float32)
    w = rhythm_window(rhythm_track(y, SR, []), 0.0, 60, 30.0)
    assert np.all(w[:, :6] == 0) and np.abs(w[:, 6:20]).max() > 0.1


def test_the_bass_accents_give_meter_and_downbeat():
    for every, phase in ((3, 1), (4, 2)):
        y, beats = _clicks(120.0, 16.0, accent_every=every, phase=phase)
        from core.features.rhythm import _flux, bass_bands
        meter, first = estimate_bars(beats, _flux(log_mel(y, SR)[:, :bass_bands()].astype(np.float64)), 31.25)
        assert (meter, first) == (every, phase)
        track = rhythm_track(y, SR, beats)
        bars = track[np.round(beats[phase::every][:3] * 30).astype(int), 1]
        np.testing.assert_allclose(bars - np.round(bars), 0.0, atol=0.02)      # downbeats at whole bars


def test_chroma_finds_the_pitch_class_of_a_tone():
    t = np.arange(SR * 2) / SR
    a440 = (0.5 * np.sin(2 * np.pi * 440 * t)).astype(np.float32)
    c = chroma(a440, SR)
    assert c.shape[1] == 12 and np.argmax(c[10:-10].mean(axis=0)) == 9          # A
    track = rhythm_track(a440, SR, [])
    assert np.argmax(track[5:-5, CHROMA].mean(axis=0)) == 9


def test_track_from_mel_is_the_track_without_chroma_and_resampling_keeps_rows():
    y, beats = _clicks(100.0, 6.0)
    full = rhythm_track(y, SR, beats)
    mel_only = track_from_mel(log_mel(y, SR), beats, len(y) / SR)
    np.testing.assert_allclose(np.delete(full, np.r_[CHROMA], axis=1), np.delete(mel_only, np.r_[CHROMA], axis=1),
                               atol=1e-5)
    assert np.all(mel_only[:, CHROMA] == 0)
    np.testing.assert_allclose(resample_track(full, [3, 4]), full[[3, 4]])
    mid = resample_track(full, [3.5])[0, BEAT]
    assert mid == pytest.approx(0.5 * (full[3, BEAT] + full[4, BEAT]))


def test_bad_inputs_are_named():
    with pytest.raises(RhythmError, match="mono"):
        rhythm_track(np.zeros((2, 100), np.float32), SR, [])
    with pytest.raises(RhythmError, match="rhythm track"):
        rhythm_window(np.zeros((10, 3)), 0.0, 5)
    with pytest.raises(RhythmError, match="bad rhythm window"):
        rhythm_window(np.zeros((10, TRACK_DIM)), float("nan"), 5)
