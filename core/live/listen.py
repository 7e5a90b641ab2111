"""Listening: a rolling, past-only analysis of the live input at the model's 16 kHz.

:class:`LiveListener` keeps the last :data:`KEEP_S` seconds of the input, and :meth:`LiveListener.hear` says
what they sound like now: the tempo and beat phase of the last :data:`TEMPO_WINDOW_S` seconds (through the
one tempo adapter, :func:`core.live.tempo.estimate_live_tempo`), the beats heard so far (each beat is kept
once it has been heard, so the beat list changes with the music: a new track's tempo replaces the old one's
within the tempo window, under two bars at a dancer's tempi), and whether the input is silent. Its
:meth:`~LiveListener.condition` is the ordinary :class:`core.pipeline.MusicCondition` of the kept audio, so
the log-Mel, the rhythm channels and the tempo lock are the offline ones, computed on the past alone.
"""
from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from core.features.audio import SILENCE_PEAK, SR, AudioClip, log_mel
from core.features.beats import BEAT_HOP, _onset_strength

from .tempo import LiveTempo, estimate_live_tempo

KEEP_S = 12.0              # audio kept for the model's window and its rhythm track
TEMPO_WINDOW_S = 4.0       # the tempo is heard on this much of the past: a new tempo wins within half of it
SILENT_S = 2.0             # the input is silent when its last seconds peak below SILENCE_PEAK
COMMIT_MARGIN_S = 0.03     # a beat this close to "now" is not kept yet (its attack may still be arriving)
ENVELOPE_FPS = SR / BEAT_HOP


@dataclass(frozen=True)
class Hearing:
    """What the input sounds like at ``now`` (seconds of input heard): the kept audio from ``start``."""

    now: float
    start: float
    samples: np.ndarray          # (n,) float32 at 16 kHz, from ``start`` to ``now``
    tempo: LiveTempo
    beats: np.ndarray            # beats heard, seconds on the session's clock, from before ``start`` to ``now``
    silent: bool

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
            keep = int(KEEP_S * SR)
            if self._buf.size > 2 * keep:      # trimmed now and then: appending stays amortised O(1)
                self._buf = self._buf[-keep:].copy()

    def hear(self) -> Hearing:
        with self._lock:
            keep = int(KEEP_S * SR)
            y = self._buf[-keep:].copy()
            total = self._total
        now = total / SR
        start = now - y.size / SR
        recent = y[-int(SILENT_S * SR):]
        silent = recent.size == 0 or float(np.max(np.abs(recent))) < SILENCE_PEAK
        tempo = self._tempo(y, now) if not silent else LiveTempo(0.0, np.zeros(0), 0.0)
        if tempo.bpm > 0:
            self._commit(tempo, now)
        self.tempo_track.append((now, tempo.bpm))
        beats = np.asarray([b for b in self._beats if b >= start - 4.0], dtype=np.float64)
        return Hearing(now, start, y, tempo, beats, silent)

    def _tempo(self, y: np.ndarray, now: float) -> LiveTempo:
        n = int(TEMPO_WINDOW_S * SR)
        seg = y[-n:]
        if seg.size < SR:
            return LiveTempo(0.0, np.zeros(0), 0.0)
        env = _onset_strength(seg, SR, BEAT_HOP)
        tempo = estimate_live_tempo(env, ENVELOPE_FPS, self.style)
        seg_start = now - seg.size / SR
        return LiveTempo(tempo.bpm, tempo.beats + seg_start, tempo.confidence)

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
        from core.pipeline import MusicCondition
        clip = AudioClip(hearing.samples, SR)
        return MusicCondition(mel=log_mel(hearing.samples, SR), beats=hearing.beats - hearing.start,
                              duration=clip.duration, clip=clip)
