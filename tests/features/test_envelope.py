"""The quick waveform a song is drawn with while it loads: its peaks are the song's, a stretch at a time."""
from __future__ import annotations

import os

import numpy as np
import pytest
import soundfile as sf

from core.features.audio import AudioError
from core.features.envelope import waveform_envelope


def test_the_envelope_holds_each_stretchs_min_and_max_of_the_mono_mix(tmp_path):
    sr = 8000
    rng = np.random.default_rng(0)
    stereo = (0.5 * rng.normal(size=(sr * 3 + 123, 2))).clip(-1, 1).astype(np.float32)
    sf.write(tmp_path / "a.wav", stereo, sr, subtype="FLOAT")
    values, rate = waveform_envelope(tmp_path / "a.wav", per_second=1000)
    mono = stereo.mean(axis=1)
    k = sr // 1000
    assert rate == pytest.approx(2 * sr / k) and values.size == 2 * -(-mono.size // k)
    np.testing.assert_allclose(values[0::2][:-1], mono[: mono.size // k * k].reshape(-1, k).min(axis=1), atol=1e-6)
    np.testing.assert_allclose(values[1::2][:-1], mono[: mono.size // k * k].reshape(-1, k).max(axis=1), atol=1e-6)
    assert values.size / rate == pytest.approx(mono.size / sr, abs=1e-3)      # the whole song's length


def test_non_finite_samples_are_drawn_as_zero_and_a_pipe_is_refused_by_name(tmp_path):
    y = np.zeros(4000, np.float32)
    y[100:200] = np.nan
    sf.write(tmp_path / "nan.wav", y, 8000, subtype="FLOAT")
    values, _ = waveform_envelope(tmp_path / "nan.wav")
    assert np.isfinite(values).all()
    os.mkfifo(tmp_path / "pipe.wav")
    with pytest.raises(AudioError, match="named pipe"):
        waveform_envelope(tmp_path / "pipe.wav")
    with pytest.raises(AudioError, match="not found"):
        waveform_envelope(tmp_path / "gone.wav")
