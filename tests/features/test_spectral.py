"""The numpy filterbank and STFT behind log_mel are librosa's, bit for bit, and log_mel needs no librosa."""
from __future__ import annotations

import subprocess
import sys

import librosa
import numpy as np
import pytest
import scipy.signal

from core.features.spectral import _hann, mel_basis, stft_power


@pytest.mark.parametrize("args", [(16000, 2048, 80, 0.0, 8000.0), (16000, 1024, 128, 0.0, 8000.0),
                                  (22050, 2048, 128, 30.0, 11025.0)])
def test_mel_basis_is_librosas(args):
    sr, n_fft, n_mels, fmin, fmax = args
    ref = librosa.filters.mel(sr=sr, n_fft=n_fft, n_mels=n_mels, fmin=fmin, fmax=fmax)
    ours = mel_basis(*args)
    assert ours.dtype == ref.dtype and np.array_equal(ours, ref)
    ours[0, 0] = 123.0                       # a copy: the cached basis is not touched
    assert np.array_equal(mel_basis(*args), ref)


def test_hann_window_is_scipys():
    for n in (1024, 2048):
        assert np.array_equal(_hann(n), scipy.signal.get_window("hann", n, fftbins=True))


@pytest.mark.parametrize("n_fft,hop,length", [(2048, 512, 2048), (2048, 512, 5000), (2048, 512, 3 * 16000 + 123),
                                              (1024, 256, 200 * 256 + 1024 + 7)])
def test_stft_power_is_librosas(n_fft, hop, length):
    y = (np.random.default_rng(length).standard_normal(length) * 0.1).astype(np.float32)
    ref = np.abs(librosa.stft(y, n_fft=n_fft, hop_length=hop, center=False)) ** 2
    ours = stft_power(y, n_fft, hop)
    assert ours.shape == ref.shape and ours.dtype == ref.dtype
    assert np.array_equal(ours, ref)


def test_stft_power_rejects_short_signals():
    with pytest.raises(ValueError, match="n_fft"):
        stft_power(np.zeros(100, np.float32), 2048, 512)


def test_log_mel_imports_neither_librosa_nor_scipy():
    code = ("import sys, numpy as np; from core.features import log_mel; "
            "log_mel(np.zeros(16000, np.float32)); "
            "print(sorted(m for m in ('librosa', 'scipy.signal', 'numba') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "[]"
