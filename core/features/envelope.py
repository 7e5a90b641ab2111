"""A song's waveform for drawing, decoded fast: the first thing the timeline shows of a song.

The full analysis of a song (the model's 16 kHz decode, its log-Mel, the beats, the rhythm track, the listening-
rate decode for playback) takes seconds; the waveform needs none of it. :func:`waveform_envelope` reads the file
once in blocks and keeps the smallest and the largest sample of each short stretch of the mono mix, which is all
that a drawn waveform shows: a 3-minute MP3 in about half a second of one core, in a few hundred kilobytes.
"""
from __future__ import annotations

import os

import numpy as np

from core.limits import check_regular_file

from .audio import DEFAULT_MAX_SECONDS, AudioError, _open_soundfile, _resolve_limit, _too_long, load_audio

PER_SECOND = 1000          # stretches a second: each gives its min and max (2000 values a second)
_BLOCK = 1 << 16


def _min_max(mono: np.ndarray, k: int) -> np.ndarray:
    """Interleaved (min, max) of each ``k`` samples (the last stretch padded with its own last sample)."""
    n = -(-mono.size // k) * k
    if n != mono.size:
        mono = np.concatenate([mono, np.full(n - mono.size, mono[-1], mono.dtype)])
    m = mono.reshape(-1, k)
    return np.stack([m.min(axis=1), m.max(axis=1)], axis=1).reshape(-1)


def waveform_envelope(path, per_second: int = PER_SECOND,
                      max_seconds: float | None = DEFAULT_MAX_SECONDS) -> tuple[np.ndarray, float]:
    """(values, values a second): the min and max of each ``1 / per_second`` s of the song's mono mix,
    interleaved, float32; drawn as samples, its peaks are the song's. Non-finite samples are drawn as 0 (the
    full decode names them). Files libsndfile cannot open go through :func:`load_audio` at a low rate.
    Raises :class:`AudioError` naming the file and the problem."""
    path = os.fspath(path)
    if not os.path.exists(path):
        raise AudioError(f"audio file not found: {path}")
    check_regular_file(path, path, AudioError)      # a FIFO or a device would block the reader
    limit = _resolve_limit(max_seconds)
    f = _open_soundfile(path)
    if f is None:
        clip = load_audio(path, sr=2 * int(per_second), max_seconds=max_seconds)
        return clip.samples, float(clip.sr)
    with f:
        sr, frames = int(f.samplerate), int(f.frames)
        if frames / max(sr, 1) > limit:
            raise _too_long(path, frames / sr, limit)
        k = max(1, sr // int(per_second))
        parts, carry = [], np.zeros(0, np.float32)
        while True:
            block = f.read(_BLOCK, dtype="float32", always_2d=True)
            if len(block) == 0:
                break
            with np.errstate(invalid="ignore", over="ignore"):
                mono = block.mean(axis=1, dtype=np.float32)
            mono = np.concatenate([carry, mono])
            whole = (mono.size // k) * k
            if whole:
                parts.append(_min_max(mono[:whole], k))
            carry = mono[whole:]
        if carry.size:
            parts.append(_min_max(carry, k))
    values = np.concatenate(parts) if parts else np.zeros(0, np.float32)
    return np.nan_to_num(values, nan=0.0, posinf=0.0, neginf=0.0).astype(np.float32), 2.0 * sr / k
