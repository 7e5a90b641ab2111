"""log_mel, mel_window and waveform_peaks: the model's frame rate and bands, alignment, padding."""
from __future__ import annotations

import librosa
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import core.features.audio as audio_mod
from core.features import (
    AUDIO_FPS,
    HOP,
    N_FFT,
    N_MELS,
    SILENCE_DB,
    SR,
    log_mel,
    mel_frames_for,
    mel_window,
    waveform_peaks,
)


def _tone(freq, seconds, sr=SR, amp=0.5):
    return (amp * np.sin(2 * np.pi * freq * np.arange(int(sr * seconds)) / sr)).astype(np.float32)


def test_constants_are_the_papers():
    assert (SR, N_MELS, HOP, N_FFT, audio_mod.FMIN, audio_mod.FMAX) == (16000, 80, 512, 2048, 0.0, 8000.0)
    assert AUDIO_FPS == 31.25


def test_frame_rate_and_shape():
    mel = log_mel(_tone(440.0, 10.0))
    assert mel.shape == (1 + 160000 // 512, 80) == (313, 80)
    assert mel.dtype == np.float32
    assert log_mel(np.zeros(100, np.float32)).shape == (1, 80)


def test_440hz_peaks_in_its_mel_band():
    mel = log_mel(_tone(440.0, 2.0))
    centres = librosa.mel_frequencies(n_mels=N_MELS + 2, fmin=0.0, fmax=8000.0)[1:-1]
    expected = int(np.argmin(np.abs(centres - 440.0)))
    assert abs(int(np.argmax(mel[5:-5].mean(axis=0))) - expected) <= 1
    high = log_mel(_tone(3000.0, 2.0))
    assert int(np.argmax(high[5:-5].mean(axis=0))) > expected + 20


def test_silence_is_the_floor_everywhere():
    mel = log_mel(np.zeros(SR, np.float32))
    assert np.all(mel == np.float32(SILENCE_DB)) and SILENCE_DB == -100.0


def test_chunked_mel_equals_librosa(monkeypatch):
    monkeypatch.setattr(audio_mod, "_MEL_CHUNK_FRAMES", 7)  # many chunk seams in a 3 s clip
    y = np.random.default_rng(0).standard_normal(3 * SR + 123).astype(np.float32) * 0.1
    ref = librosa.feature.melspectrogram(y=y, sr=SR, n_fft=N_FFT, hop_length=HOP, n_mels=N_MELS, fmin=0.0,
                                         fmax=8000.0, power=2.0)
    ref_db = 10 * np.log10(np.maximum(ref, 1e-10)).T
    np.testing.assert_allclose(log_mel(y), ref_db, atol=1e-3)


def test_other_sample_rates_are_resampled_first():
    a = log_mel(_tone(440.0, 4.0, sr=16000))
    b = log_mel(_tone(440.0, 4.0, sr=22050), sr=22050)
    assert a.shape == b.shape
    np.testing.assert_allclose(a[5:-5].mean(0), b[5:-5].mean(0), atol=1.0)


def test_log_mel_rejects_bad_input():
    with pytest.raises(ValueError, match="mono"):
        log_mel(np.zeros((100, 2), np.float32))
    with pytest.raises(ValueError, match="NaN"):
        log_mel(np.array([0.0, np.nan], np.float32))


def test_mel_window_alignment_and_padding():
    mel = np.arange(100 * N_MELS, dtype=np.float32).reshape(100, N_MELS)
    assert mel_frames_for(240) == 250 and mel_frames_for(30) == 32 and mel_frames_for(60, 20.0) == 94
    w = mel_window(mel, 1.0, 30)
    assert w.shape == (32, N_MELS)
    np.testing.assert_array_equal(w, mel[31:63])  # round(1.0 * 31.25) = 31
    tail = mel_window(mel, 3.0, 30)  # starts at frame 94 of 100: 6 real frames, then silence
    np.testing.assert_array_equal(tail[:6], mel[94:])
    assert np.all(tail[6:] == SILENCE_DB)
    assert np.all(mel_window(mel, 60.0, 30) == SILENCE_DB)
    with pytest.raises(ValueError, match="log-Mel"):
        mel_window(mel[:, :10], 0.0, 30)
    with pytest.raises(ValueError, match="start_seconds"):
        mel_window(mel, -1.0, 30)


def test_waveform_peaks_against_a_loop():
    y = np.random.default_rng(3).standard_normal(1003).astype(np.float32)
    mins, maxs = waveform_peaks(y, 10)
    edges = (np.arange(11) * 1003) // 10
    for i in range(10):
        assert mins[i] == y[edges[i]: edges[i + 1]].min() and maxs[i] == y[edges[i]: edges[i + 1]].max()
    few_min, few_max = waveform_peaks(np.array([1.0, -2.0, 3.0], np.float32), 6)
    np.testing.assert_array_equal(few_min, [1, 1, -2, -2, 3, 3])
    np.testing.assert_array_equal(few_max, few_min)
    empty = waveform_peaks(np.zeros(0, np.float32), 4)
    assert all(np.array_equal(e, np.zeros(4)) for e in empty)
    with pytest.raises(ValueError, match="n_bins"):
        waveform_peaks(y, 0)


@settings(max_examples=40, deadline=None)
@given(arrays(np.float32, st.integers(1, 500), elements=st.floats(-1, 1, width=32)), st.integers(1, 300))
def test_waveform_peaks_properties(y, n_bins):
    mins, maxs = waveform_peaks(y, n_bins)
    assert mins.shape == maxs.shape == (n_bins,)
    assert np.all(mins <= maxs)
    assert mins.min() == y.min() and maxs.max() == y.max()
