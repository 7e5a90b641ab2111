"""The live tempo: the one place the live mode asks for a tempo and a beat phase.

Everything else in :mod:`core.live` calls :func:`estimate_live_tempo` and nothing else, so the song-tempo
tempo logic is the song's (:mod:`core.features.tempo`: the salience on a log-tempo grid, the level near the
style's tempo or, without a style, from the music alone; no octave folding) on the past window of the onset
envelope, below ``LIVE_TOP_BPM``. On a few seconds of a click track that level can fall an octave low, so
without a style the double wins where its comb holds as much sound. The tempo is refined on a comb, and the
beat phase is the comb of that period that best fits the envelope, the latest beats weighted most, so it uses
the past only.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DOUBLE_SHARE = 0.8     # the double tempo wins where its comb holds this share of the tempo's
PHASE_STEP = 0.25      # frames between the beat phases tried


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
    from core.features.tempo import LIVE_TOP_BPM, STYLE_TEMPO_PRIOR, TEMPO_RANGE, choose_level, tempo_salience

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
    # the tempogram's lag grid is coarse (89.3 or 91.5 BPM for 90 at 62.5 frames/s): refined on the comb, and of a
    # tempo and its double the faster where its extra beats carry as much sound (a 150 BPM click is not 75)
    if style not in STYLE_TEMPO_PRIOR and 2 * bpm <= LIVE_TOP_BPM and \
            _comb(x, fps * 30.0 / bpm).max() >= DOUBLE_SHARE * _comb(x, fps * 60.0 / bpm).max():
        bpm *= 2
    grid = bpm * np.linspace(0.96, 1.04, 41)
    best = [_comb(x, fps * 60.0 / b).max() for b in grid]
    bpm = float(grid[int(np.argmax(best))])
    scores = _comb(x, fps * 60.0 / bpm)
    k = int(np.argmax(scores))
    period = 60.0 / bpm
    last = (env.size - 1 - k * PHASE_STEP) / fps
    beats = last - period * np.arange(int(last // period) + 1)[::-1]
    confidence = float((scores[k] - scores.mean()) / (scores[k] + 1e-12))
    return LiveTempo(bpm, beats[beats >= 0], max(0.0, min(1.0, confidence)))


def _comb(x: np.ndarray, p: float) -> np.ndarray:
    """For each phase (in steps of PHASE_STEP frames back from the window's end) the mean, over the teeth of a
    comb of period ``p`` frames, of the envelope's largest value within a frame of the tooth."""
    n = x.size
    phases = np.arange(0.0, p, PHASE_STEP)
    m = int((n - 2) // p)
    teeth = np.rint((n - 1 - phases[:, None]) - p * np.arange(m)[None, :]).astype(np.int64)
    ok = (teeth >= 1) & (teeth < n - 1)
    t = np.clip(teeth, 1, n - 2)
    v = np.maximum(np.maximum(x[t - 1], x[t]), x[t + 1]) * ok
    return v.sum(axis=1) / np.maximum(ok.sum(axis=1), 1)
