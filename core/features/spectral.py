"""The two spectral pieces of the model's log-Mel in plain numpy: librosa's Slaney mel filterbank and its
uncentred STFT, with librosa's arithmetic step for step (``tests/features/test_spectral.py`` checks them equal
to librosa's, bit for bit).

Why not librosa itself: its first ``filters.mel`` and ``stft`` calls import scipy.signal, numba and joblib,
about 2.7 s on a 2-core CPU before the first mel frame, longer than generating a 10-second dance. The beat
tracker, which needs much more of librosa, still uses it, and only when beats are asked for.
"""
from __future__ import annotations

import functools

import numpy as np

_F_SP = 200.0 / 3            # Slaney mel scale: linear below 1 kHz, logarithmic above
_MIN_LOG_HZ = 1000.0
_MIN_LOG_MEL = _MIN_LOG_HZ / _F_SP
_LOGSTEP = np.log(6.4) / 27.0
_BLOCK_FRAMES = 256


def _hz_to_mel(hz: float) -> float:
    hz = np.asanyarray(hz)
    mel = (hz - 0.0) / _F_SP
    if hz >= _MIN_LOG_HZ:
        mel = _MIN_LOG_MEL + np.log(hz / _MIN_LOG_HZ) / _LOGSTEP
    return mel


def _mel_to_hz(mels: np.ndarray) -> np.ndarray:
    freqs = 0.0 + _F_SP * mels
    log_t = mels >= _MIN_LOG_MEL
    freqs[log_t] = _MIN_LOG_HZ * np.exp(_LOGSTEP * (mels[log_t] - _MIN_LOG_MEL))
    return freqs


@functools.lru_cache(maxsize=8)
def _mel_basis_cached(sr: int, n_fft: int, n_mels: int, fmin: float, fmax: float) -> np.ndarray:
    weights = np.zeros((n_mels, int(1 + n_fft // 2)), dtype=np.float32)
    fftfreqs = np.fft.rfftfreq(n=n_fft, d=1.0 / sr)
    mel_f = _mel_to_hz(np.linspace(_hz_to_mel(fmin), _hz_to_mel(fmax), n_mels + 2))
    fdiff = np.diff(mel_f)
    ramps = np.subtract.outer(mel_f, fftfreqs)
    for i in range(n_mels):
        lower = -ramps[i] / fdiff[i]
        upper = ramps[i + 2] / fdiff[i + 1]
        weights[i] = np.maximum(0, np.minimum(lower, upper))
    enorm = 2.0 / (mel_f[2:n_mels + 2] - mel_f[:n_mels])
    weights *= enorm[:, np.newaxis]
    weights.setflags(write=False)
    return weights


def mel_basis(sr: int, n_fft: int, n_mels: int, fmin: float, fmax: float) -> np.ndarray:
    """``librosa.filters.mel(sr=sr, n_fft=n_fft, n_mels=n_mels, fmin=fmin, fmax=fmax)`` (Slaney scale and norm),
    float32 ``(n_mels, 1 + n_fft // 2)``; a fresh writable copy."""
    return _mel_basis_cached(int(sr), int(n_fft), int(n_mels), float(fmin), float(fmax)).copy()


@functools.lru_cache(maxsize=8)
def _hann(n: int) -> np.ndarray:
    """scipy.signal.get_window('hann', n, fftbins=True): the periodic window, by scipy's general_cosine."""
    fac = np.linspace(-np.pi, np.pi, n + 1)
    w = np.zeros(n + 1)
    for k, a in enumerate((0.5, 0.5)):
        w += a * np.cos(k * fac)
    w = w[:-1]
    w.setflags(write=False)
    return w


def stft_power(y: np.ndarray, n_fft: int, hop: int) -> np.ndarray:
    """``np.abs(librosa.stft(y, n_fft=n_fft, hop_length=hop, center=False)) ** 2`` for float32 ``y``:
    ``(1 + n_fft // 2, 1 + (len(y) - n_fft) // hop)`` float32."""
    y = np.ascontiguousarray(y, dtype=np.float32)
    if y.ndim != 1 or y.shape[0] < n_fft:
        raise ValueError(f"stft_power needs a 1-D signal of at least n_fft={n_fft} samples, got shape {y.shape}")
    frames = np.lib.stride_tricks.sliding_window_view(y, n_fft)[::hop].T       # (n_fft, n_frames) view
    window = _hann(n_fft)[:, None]
    out = np.empty((1 + n_fft // 2, frames.shape[1]), dtype=np.float32)
    for a in range(0, frames.shape[1], _BLOCK_FRAMES):     # bounded float64 temporaries on long songs
        b = min(a + _BLOCK_FRAMES, frames.shape[1])
        # librosa: the float64 window times the float32 frames, numpy's rfft in float64, stored as complex64
        spec = np.fft.rfft(window * frames[:, a:b], axis=0).astype(np.complex64)
        out[:, a:b] = np.abs(spec) ** 2
    return out
