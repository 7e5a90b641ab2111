"""The numpy tempograms behind the tempo's salience are librosa's, and the live tempo needs no librosa."""
from __future__ import annotations

import subprocess
import sys

import librosa
import numpy as np
import pytest

from core.features.tempogram import (
    autocorrelation_tempogram,
    centred_stft,
    fourier_tempo_frequencies,
    fourier_tempogram,
)


def _envelope(n, seed):
    rng = np.random.default_rng(seed)
    env = np.maximum(rng.standard_normal(n), 0.0)
    env[:: 16] += 3.0                                            # a pulse, so the columns differ
    return env


@pytest.mark.parametrize("n,win", [(1000, 250), (2000, 500), (300, 300), (251, 250), (90, 64)])
def test_tempograms_are_librosas(n, win):
    """Windows up to the envelope's length, as tempo_salience asks for them."""
    env = _envelope(n, n)
    ref = librosa.feature.tempogram(onset_envelope=env, sr=31.25, hop_length=1, win_length=win)
    ours = autocorrelation_tempogram(env, win)
    assert ours.shape == ref.shape
    np.testing.assert_allclose(ours, ref, rtol=1e-9, atol=1e-12)
    ref_f = librosa.feature.fourier_tempogram(onset_envelope=env, sr=31.25, hop_length=1, win_length=win)
    ours_f = fourier_tempogram(env, win)
    assert ours_f.shape == ref_f.shape and ours_f.dtype == ref_f.dtype
    np.testing.assert_allclose(ours_f, ref_f, rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(fourier_tempo_frequencies(31.25, win),
                                  librosa.fourier_tempo_frequencies(sr=31.25, hop_length=1, win_length=win))


def test_silence_and_a_long_hop_are_librosas():
    env = np.zeros(600)
    env[300:] = _envelope(300, 1)
    ref = librosa.feature.tempogram(onset_envelope=env, sr=31.25, hop_length=1, win_length=128)
    np.testing.assert_allclose(autocorrelation_tempogram(env, 128), ref, rtol=1e-9, atol=1e-12)
    x = _envelope(4000, 2)
    ref = librosa.stft(x, n_fft=1000, hop_length=8, window="hann", center=True)
    np.testing.assert_allclose(centred_stft(x, 1000, 8), ref, rtol=1e-9, atol=1e-9)


def test_the_live_tempo_imports_neither_librosa_nor_numba():
    """What live mode reads the input's tempo with (core.live.listen: the onset envelope of its power frames, then
    the tempo of its past) leaves librosa, numba and scipy.signal out of the window (about 170 MB)."""
    code = ("import sys, numpy as np; from core.live.tempo import estimate_live_tempo; "
            "from core.features.beats import onset_from_power; "
            "p = np.full((128, 500), 1e-4, np.float32); p[:, ::31] = 1.0; env = onset_from_power(p, 16000, 256); "
            "t = estimate_live_tempo(env, 62.5); "
            "print(round(t.bpm), [m for m in ('librosa', 'numba', 'scipy.signal') if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out[0] in ("121", "120", "242") and out[1:] == ["[]"], out


@pytest.mark.parametrize("frames", [2, 50, 700])
def test_onset_envelope_from_power_is_librosas(frames):
    from core.features.beats import _ENVELOPE_DELAY_FRAMES, BEAT_N_FFT, BEAT_N_MELS, onset_from_power
    rng = np.random.default_rng(frames)
    power = (rng.gamma(0.5, size=(BEAT_N_MELS, frames)) * 1e-3).astype(np.float32)
    power[:, ::7] *= 50.0                                        # onsets
    power[:3] = 0.0                                              # silent bands meet amin and top_db
    db = librosa.power_to_db(power)
    ref = librosa.onset.onset_strength(S=db, sr=16000, hop_length=160, n_fft=BEAT_N_FFT, center=False)
    d = _ENVELOPE_DELAY_FRAMES
    ref = np.concatenate([np.zeros(d, np.float32), ref[: max(len(ref) - d, 0)]]).astype(np.float32)
    ours = onset_from_power(power, 16000, 160)
    assert ours.dtype == np.float32 and ours.shape == ref.shape
    np.testing.assert_allclose(ours, ref, rtol=1e-6, atol=1e-6)
