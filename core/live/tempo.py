"""The live tempo: the one place the live mode asks for a tempo and a beat phase.

Everything else in :mod:`core.live` calls :func:`estimate_live_tempo` and nothing else, so the song-tempo
tempo logic is the song's (:mod:`core.features.tempo`: the salience on a log-tempo grid, the level near the
style's tempo or, without a style, from the music alone; no octave folding) on the past window of the onset
envelope, below :data:`core.features.tempo.LIVE_TOP_BPM`, and without a style its double where its comb holds as
much sound (:func:`core.features.tempo.double_on_a_comb`: every level rule has that one home). The tempo is
refined on a comb, and the beat phase is the comb of that period that best fits the envelope, the latest beats
weighted most, so it uses the past only.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LiveTempo:
    """A tempo heard on a past window: ``bpm`` (0 for none: silence, too little sound), the beat times it puts
    in the window (seconds from the envelope's first frame; the last at or before its end) and how clearly the
    tempo stood out (0-1)."""

    bpm: float
    beats: np.ndarray
    confidence: float

    @property
    def period(self) -> float:
        return 60.0 / self.bpm if self.bpm > 0 else float("inf")

    def phase(self, t: float) -> float:
        """The beat phase (0-1) at time ``t`` on the envelope's clock, extrapolated from the last beat."""
        if self.bpm <= 0 or self.beats.size == 0:
            return 0.0
        return float(((t - self.beats[-1]) / self.period) % 1.0)


NO_TEMPO = LiveTempo(0.0, np.zeros(0), 0.0)


def estimate_live_tempo(onset_envelope: np.ndarray, fps: float, style: str | None = None) -> LiveTempo:
    """The tempo and beats of a past window of an onset envelope sampled at ``fps`` frames a second.

    ``style`` (a key of ``core.features.tempo.STYLE_TEMPO_PRIOR``) picks the level near its tempo."""
    from core.features.tempo import (
        LIVE_TOP_BPM,
        PHASE_STEP,
        STYLE_TEMPO_PRIOR,
        TEMPO_RANGE,
        choose_level,
        comb,
        comb_peaks,
        double_on_a_comb,
        tempo_salience,
    )

    env = np.asarray(onset_envelope, dtype=np.float64).reshape(-1)
    if env.size < fps * 1.5 or not np.isfinite(env).all() or float(env.max(initial=0.0)) <= 1e-6:
        return NO_TEMPO
    # the song-tempo estimator's level (core.features.tempo: no octave folding, the style's level) on the past
    sal = tempo_salience(env, fps)
    if sal is None:
        return NO_TEMPO
    bpm = choose_level(sal, STYLE_TEMPO_PRIOR.get(style or ""), top=LIVE_TOP_BPM)
    if not TEMPO_RANGE[0] <= bpm <= LIVE_TOP_BPM:
        return NO_TEMPO
    x = env * np.linspace(0.3, 1.0, env.size)             # the newest sound counts most
    # the tempogram's lag grid is coarse (89.3 or 91.5 BPM for 90 at 62.5 frames/s): refined on the comb
    if style not in STYLE_TEMPO_PRIOR:
        bpm = double_on_a_comb(x, fps, bpm)
    grid = bpm * np.linspace(0.96, 1.04, 41)
    peaks = comb_peaks(x)                                  # once for the 42 combs below
    best = [comb(x, fps * 60.0 / b, peaks).max() for b in grid]
    bpm = float(grid[int(np.argmax(best))])
    scores = comb(x, fps * 60.0 / bpm, peaks)
    k = int(np.argmax(scores))
    period = 60.0 / bpm
    last = (env.size - 1 - k * PHASE_STEP) / fps
    beats = last - period * np.arange(int(last // period) + 1)[::-1]
    confidence = float((scores[k] - scores.mean()) / (scores[k] + 1e-12))
    return LiveTempo(bpm, beats[beats >= 0], max(0.0, min(1.0, confidence)))

