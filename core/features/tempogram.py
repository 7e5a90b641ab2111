"""librosa's two tempograms and its centred STFT of an onset envelope, in plain numpy, for the tempo's salience.

Why not librosa itself: its tempogram and STFT import scipy.signal, numba and llvmlite, about 200 MB of the
window's memory once live mode reads the input's tempo (the song's beats are tracked in a helper process, so
without live mode the window never imported them). These follow librosa 0.11's arithmetic step for step
(``tests/features/test_tempogram.py`` checks them against librosa's to float64 rounding).
"""
from __future__ import annotations

import numpy as np
from scipy.fft import next_fast_len  # scipy.fft alone: not scipy.signal, numba or llvmlite

from .spectral import _hann


def _frames(x: np.ndarray, length: int, hop: int) -> np.ndarray:
    """librosa.util.frame of a 1-D signal: ``(length, n_frames)`` (a view)."""
    return np.lib.stride_tricks.sliding_window_view(x, length)[::hop].T


def autocorrelation_tempogram(envelope: np.ndarray, win_length: int) -> np.ndarray:
    """``librosa.feature.tempogram(onset_envelope=envelope, hop_length=1, win_length=win_length)``: the
    centred, Hann-windowed autocorrelation of each frame, each column scaled to a maximum of 1."""
    env = np.asarray(envelope, dtype=np.float64).reshape(-1)
    n = env.size
    half = win_length // 2
    padded = np.pad(env, (half, half), mode="linear_ramp", end_values=(0, 0))
    frames = _frames(padded, win_length, 1)[:, :n] * _hann(win_length)[:, None]
    n_pad = next_fast_len(2 * win_length - 1, real=True)      # what librosa's autocorrelation pads to
    power = np.abs(np.fft.rfft(frames, n=n_pad, axis=0)) ** 2
    ac = np.fft.irfft(power, n=n_pad, axis=0)[:win_length]
    peak = np.max(np.abs(ac), axis=0, keepdims=True)
    peak[peak < np.finfo(ac.dtype).tiny] = 1.0              # librosa.util.normalize leaves silent columns alone
    return ac / peak


def centred_stft(x: np.ndarray, n_fft: int, hop: int) -> np.ndarray:
    """``librosa.stft(x, n_fft=n_fft, hop_length=hop, center=True, window="hann")`` of a float64 signal (zero
    padding of ``n_fft // 2`` at each end): ``(1 + n_fft // 2, n_frames)`` complex128."""
    y = np.asarray(x, dtype=np.float64).reshape(-1)
    y = np.pad(y, (n_fft // 2, n_fft // 2), mode="constant")
    if y.size < n_fft:
        raise ValueError(f"a centred STFT of n_fft={n_fft} needs at least {n_fft - 2 * (n_fft // 2)} samples")
    return np.fft.rfft(_hann(n_fft)[:, None] * _frames(y, n_fft, hop), axis=0)


def fourier_tempogram(envelope: np.ndarray, win_length: int) -> np.ndarray:
    """``librosa.feature.fourier_tempogram(onset_envelope=envelope, hop_length=1, win_length=win_length)``."""
    return centred_stft(envelope, win_length, 1)


def fourier_tempo_frequencies(fps: float, win_length: int) -> np.ndarray:
    """``librosa.fourier_tempo_frequencies(sr=fps, hop_length=1, win_length=win_length)`` (BPM)."""
    return np.fft.rfftfreq(win_length, 1.0 / (fps * 60.0))
