"""Listening: a rolling, past-only analysis of the live input at the model's 16 kHz.

:class:`LiveListener` keeps the last :data:`KEEP_S` seconds of the input, and :meth:`LiveListener.hear` says
what they sound like now: the tempo and beat phase of the last :data:`TEMPO_WINDOW_S` seconds (through the
one tempo adapter, :func:`core.live.tempo.estimate_live_tempo`), the beats heard so far (each beat is kept
once it has been heard, so the beat list changes with the music: a new track's tempo replaces the old one's
within the tempo window, under two bars at a dancer's tempi), and whether the input is silent. Its
:meth:`~LiveListener.condition` is the ordinary :class:`core.pipeline.MusicCondition` of the kept audio, so
the log-Mel, the rhythm channels and the tempo lock are the offline ones, computed on the past alone.

The spectra are frame-local, so each hop computes only its new frames (:class:`_Frames`): the log-Mel and the
chroma of the kept audio share one STFT a frame, and the onset envelope's mel power is kept likewise; only the
last frames, whose centred window reaches past "now" (zero-padded, as offline at a clip's end), are made again
at every hearing. The kept audio starts on the STFT's frame grid, so a cached frame is the frame offline
analysis of the kept audio would make (but for the first two, whose window sees the sound before the kept
start instead of zeros).
"""
from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from core.features.audio import AMIN, FMAX, FMIN, HOP, N_FFT, N_MELS, SILENCE_DB, SILENCE_PEAK, SR, AudioClip
from core.features.beats import BEAT_HOP, BEAT_N_FFT, BEAT_N_MELS, onset_from_power

from .tempo import LiveTempo, estimate_live_tempo

KEEP_S = 12.0              # audio kept for the model's window and its rhythm track
TEMPO_WINDOW_S = 4.0       # the tempo is heard on this much of the past: a new tempo wins within half of it
SILENT_S = 2.0             # the input is silent when its last seconds peak below SILENCE_PEAK
COMMIT_MARGIN_S = 0.03     # a beat this close to "now" is not kept yet (its attack may still be arriving)
ENVELOPE_FPS = SR / BEAT_HOP
GRID = HOP                 # the kept audio starts on this sample grid (a multiple of HOP and BEAT_HOP)


class _Frames:
    """Centred STFT frames of a growing signal on the absolute grid ``k * hop`` (samples before the first are
    zeros), each reduced to ``(D,)`` by ``reduce(power (1 + n_fft // 2, n)) -> (D, n)``: a frame is computed once
    when its window lies in the heard signal; the last few (their window reaches past the end) at every call."""

    def __init__(self, n_fft: int, hop: int, reduce):
        self.n_fft, self.hop, self.reduce = n_fft, hop, reduce
        self._first = 0                       # absolute index of self._rows[0]
        self._rows: np.ndarray | None = None  # (n, D) final frames

    def frames(self, buf: np.ndarray, buf_start: int, total: int, k0: int, k1: int) -> np.ndarray:
        """Frames ``k0 .. k1 - 1`` (absolute indices) of the signal whose samples ``buf_start .. total - 1`` are
        ``buf``; ``k0 * hop - n_fft // 2`` must be at or after ``buf_start`` unless that is before 0."""
        from core.features.spectral import stft_power
        half, hop = self.n_fft // 2, self.hop
        n_final = max(0, (total - half) // hop + 1)         # frames whose window ends at or before `total`
        have = self._first + (0 if self._rows is None else self._rows.shape[0])
        if self._rows is None or have < k0 or self._first > k0:
            self._first, self._rows, have = k0, None, k0
        if n_final > have:
            new = self._compute(buf, buf_start, total, have, n_final, stft_power)
            self._rows = new if self._rows is None else np.concatenate([self._rows, new])
        if self._first < k0:                                 # forget what the kept audio no longer reaches
            self._rows = self._rows[k0 - self._first:] if self._rows is not None else None
            self._first = k0
        final = self._rows[:max(0, min(k1, n_final) - k0)] if self._rows is not None else None
        tail_from = max(k0, n_final)
        parts = [] if final is None else [final]
        if k1 > tail_from:
            parts.append(self._compute(buf, buf_start, total, tail_from, k1, stft_power))
        return np.concatenate(parts) if len(parts) > 1 else parts[0]

    def _compute(self, buf, buf_start, total, a, b, stft_power) -> np.ndarray:
        half, hop = self.n_fft // 2, self.hop
        lo, hi = a * hop - half, (b - 1) * hop + half        # the samples frames a .. b-1 need
        seg = np.zeros(hi - lo, np.float32)
        s0, s1 = max(lo, buf_start, 0), min(hi, total)
        if s1 > s0:
            seg[s0 - lo:s1 - lo] = buf[s0 - buf_start:s1 - buf_start]
        return np.ascontiguousarray(self.reduce(stft_power(seg, self.n_fft, hop)).T, dtype=np.float32)


def _music_reduce():
    """The log-Mel (80, as :func:`core.features.audio.log_mel`) and the chroma (12, as
    :func:`core.features.rhythm.chroma` before its per-frame norm) of one power spectrum, side by side."""
    from core.features.rhythm import _chroma_basis
    from core.features.spectral import mel_basis
    basis = np.concatenate([mel_basis(SR, N_FFT, N_MELS, FMIN, FMAX),
                            _chroma_basis(SR, N_FFT).astype(np.float32)]).astype(np.float32)

    def reduce(power):
        out = basis @ power
        db = 10.0 * np.log10(np.maximum(out[:N_MELS], AMIN))
        out[:N_MELS] = np.maximum(db, np.float32(SILENCE_DB))
        return out
    return reduce


def _onset_reduce():
    from core.features.spectral import mel_basis
    basis = mel_basis(SR, BEAT_N_FFT, BEAT_N_MELS, 0.0, SR / 2.0)
    return lambda power: basis @ power


@dataclass(frozen=True)
class Hearing:
    """What the input sounds like at ``now`` (seconds of input heard): the kept audio from ``start``."""

    now: float
    start: float
    samples: np.ndarray          # (n,) float32 at 16 kHz, from ``start`` to ``now``
    tempo: LiveTempo
    beats: np.ndarray            # beats heard, seconds on the session's clock, from before ``start`` to ``now``
    silent: bool
    music: np.ndarray | None = None   # (1 + n // HOP, 80 + 12): the samples' log-Mel and chroma (unnormed)

    @property
    def bpm(self) -> float:
        return self.tempo.bpm


class LiveListener:
    """The input's recent past; :meth:`feed` from one thread, :meth:`hear` from another."""

    def __init__(self, style: str | None = None):
        self.style = style
        self._lock = threading.Lock()
        self._buf = np.zeros(0, dtype=np.float32)
        self._total = 0                   # samples fed since the start
        self._music = _Frames(N_FFT, HOP, _music_reduce())
        self._onsets = _Frames(BEAT_N_FFT, BEAT_HOP, _onset_reduce())
        self._beats: list[float] = []
        self.tempo_track: list[tuple[float, float]] = []    # (seconds, BPM) of each hearing

    @property
    def heard_s(self) -> float:
        return self._total / SR

    def feed(self, samples: np.ndarray) -> None:
        y = np.asarray(samples, dtype=np.float32).reshape(-1)
        with self._lock:
            self._buf = np.concatenate([self._buf, y])
            self._total += y.size
            keep = int(KEEP_S * SR) + 2 * N_FFT     # with the context of the first frames' windows
            if self._buf.size > 2 * keep:      # trimmed now and then: appending stays amortised O(1)
                self._buf = self._buf[-keep:].copy()

    def hear(self) -> Hearing:
        with self._lock:
            buf, total = self._buf, self._total    # feed() makes a new array: this one stays as it is
        buf_start = total - buf.size
        first = max(0, (total - int(KEEP_S * SR)) // GRID * GRID)   # the kept audio, from a frame of the grid
        y = buf[first - buf_start:].copy()
        now = total / SR
        start = first / SR
        recent = y[-int(SILENT_S * SR):]
        silent = recent.size == 0 or float(np.max(np.abs(recent))) < SILENCE_PEAK
        tempo = self._tempo(buf, buf_start, total) if not silent else LiveTempo(0.0, np.zeros(0), 0.0)
        if tempo.bpm > 0:
            self._commit(tempo, now)
        self.tempo_track.append((now, tempo.bpm))
        beats = np.asarray([b for b in self._beats if b >= start - 4.0], dtype=np.float64)
        music = self._music.frames(buf, buf_start, total, first // HOP, first // HOP + 1 + y.size // HOP)
        return Hearing(now, start, y, tempo, beats, silent, music)

    def _tempo(self, buf: np.ndarray, buf_start: int, total: int) -> LiveTempo:
        n = int(TEMPO_WINDOW_S * SR)
        first = max(0, (total - n) // BEAT_HOP * BEAT_HOP)
        if total - first < SR:
            return LiveTempo(0.0, np.zeros(0), 0.0)
        k0 = first // BEAT_HOP
        power = self._onsets.frames(buf, buf_start, total, k0, k0 + 1 + (total - first) // BEAT_HOP)
        env = onset_from_power(power.T, SR, BEAT_HOP)
        tempo = estimate_live_tempo(env, ENVELOPE_FPS, self.style)
        return LiveTempo(tempo.bpm, tempo.beats + first / SR, tempo.confidence)

    def _commit(self, tempo: LiveTempo, now: float) -> None:
        """Keep the estimate's beats that are heard and lie at least half a beat after the last one kept."""
        half = 0.5 * tempo.period
        for b in tempo.beats:
            if b > now - COMMIT_MARGIN_S:
                break
            if not self._beats or b > self._beats[-1] + half:
                self._beats.append(float(b))
        cut = now - KEEP_S - 8.0
        if self._beats and self._beats[0] < cut:
            self._beats = [b for b in self._beats if b >= cut]

    @staticmethod
    def condition(hearing: Hearing):
        """The kept audio as the pipeline's :class:`~core.pipeline.MusicCondition` (its clock from ``start``)."""
        from core.features.audio import log_mel
        from core.features.rhythm import rhythm_track
        from core.pipeline import MusicCondition
        clip = AudioClip(hearing.samples, SR)
        beats = hearing.beats - hearing.start
        if hearing.music is None:
            return MusicCondition(mel=log_mel(hearing.samples, SR), beats=beats, duration=clip.duration, clip=clip)
        mel = np.ascontiguousarray(hearing.music[:, :N_MELS])
        ch = hearing.music[:, N_MELS:]
        top = ch.max(axis=1, keepdims=True)                      # core.features.rhythm.chroma's per-frame norm
        ch = np.where(top > 1e-8, ch / np.maximum(top, 1e-8), 0.0).astype(np.float32)
        track = rhythm_track(hearing.samples, SR, beats, mel, chroma_frames=ch)
        return MusicCondition(mel=mel, beats=beats, duration=clip.duration, clip=clip, track=track)
