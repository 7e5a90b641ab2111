"""The song's tempo as the editor shows and corrects it.

A song's beats come from the tracker (or a tempo map beside it), at the level a dancer steps to
(:mod:`core.features.tempo`), which can still be an octave off (a slowed rock song's eighths). The user sees the
tempo (:class:`Tempo`: BPM and meter) and corrects it: halved, doubled, tapped (:class:`TapTempo`) or typed.
A correction (:class:`TempoCorrection`) is a value the undo stack and the project file keep; the beats it gives
(:func:`corrected_beats`) are then the song's beats everywhere: the tempo lock (through :func:`retimed_music`),
beat snapping, the bar re-roll, the beat grid and the metrics.

Qt-free and numpy only; the meter's estimate reads the bass of the song's log-Mel (what the rhythm channels'
bar coordinate reads, :func:`core.features.rhythm.estimate_bars`).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

MIN_BPM, MAX_BPM = 20.0, 400.0
METERS = (2, 3, 4)            # beats per bar a user can choose (the estimate picks 3 or 4)
TAP_RESET_S = 2.0             # a pause this long starts a new run of taps
TAP_KEEP = 8                  # the tempo of a run is the mean interval of its last taps
RATIO_TOLERANCE = 0.04        # a correction within 4 % of n or 1/n times the tracked tempo keeps their timing
MIN_TRACKED_BEATS = 4         # fewer tracked beats have no tempo (silence, a clip too short to track)


class TempoError(ValueError):
    """A tempo correction the editor cannot take (a number that is no tempo, an unknown meter)."""


def check_bpm(bpm) -> float:
    try:
        v = float(bpm)
    except (TypeError, ValueError):
        raise TempoError(f"a tempo is a number of beats per minute, got {bpm!r}") from None
    if isinstance(bpm, bool) or not math.isfinite(v) or not MIN_BPM <= v <= MAX_BPM:
        raise TempoError(f"a tempo must be {MIN_BPM:g} to {MAX_BPM:g} BPM, got {bpm!r}")
    return v


def check_meter(beats_per_bar) -> int:
    if isinstance(beats_per_bar, bool) or not isinstance(beats_per_bar, (int, np.integer)) \
            or int(beats_per_bar) not in METERS:
        raise TempoError(f"a bar has {', '.join(map(str, METERS))} beats here, got {beats_per_bar!r}")
    return int(beats_per_bar)


@dataclass(frozen=True)
class TempoCorrection:
    """The user's tempo for the song: ``bpm`` beats a minute, ``beats_per_bar`` to a bar. ``style``: the style
    whose level the tracked beats it corrects were at (the prompt's when it was made; None: no style), so that the
    corrected beats stay where they are whatever the prompt names later: the user's correction wins."""

    bpm: float
    beats_per_bar: int = 4
    style: str | None = None

    def __post_init__(self):
        object.__setattr__(self, "bpm", check_bpm(self.bpm))
        object.__setattr__(self, "beats_per_bar", check_meter(self.beats_per_bar))
        if self.style is not None and (not isinstance(self.style, str) or not 0 < len(self.style) <= 64):
            raise TempoError(f"a tempo correction's style is a style's name, got {self.style!r}"[:200])

    def to_dict(self) -> dict:
        d = {"bpm": float(self.bpm), "beats_per_bar": int(self.beats_per_bar)}
        return d | ({"style": self.style} if self.style is not None else {})

    @classmethod
    def from_dict(cls, d) -> TempoCorrection:
        """From :meth:`to_dict`'s dict; anything else is a :class:`TempoError` naming what is wrong."""
        if not isinstance(d, dict) or "bpm" not in d:
            raise TempoError(f"a tempo correction is {{'bpm': ..., 'beats_per_bar': ...}}, got {d!r}"[:200])
        return cls(d["bpm"], d.get("beats_per_bar", 4), d.get("style"))


@dataclass(frozen=True)
class Tempo:
    """What the controls show: the tempo (None: the song has no beat), the meter, the first downbeat's beat
    index, and whether the user corrected it."""

    bpm: float | None
    beats_per_bar: int = 4
    downbeat: int = 0
    corrected: bool = False

    def label(self) -> str:
        """"128.0 BPM, 4/4"; "no beat found" for a song without one."""
        if self.bpm is None:
            return "no beat found"
        return f"{self.bpm:.1f} BPM, {self.beats_per_bar}/4"


# --- the tracked tempo ------------------------------------------------------------------------------------
def _clean(beats) -> np.ndarray:
    b = np.asarray(beats if beats is not None else [], dtype=np.float64).reshape(-1)
    return np.unique(b[np.isfinite(b)])


def tempo_of(beats) -> float | None:
    """Beats per minute of the median beat interval; None with fewer than :data:`MIN_TRACKED_BEATS` beats."""
    b = _clean(beats)
    if b.size < MIN_TRACKED_BEATS:
        return None
    d = float(np.median(np.diff(b)))
    return 60.0 / d if d > 0 else None


def meter_of(beats, mel=None, beats_per_bar: int | None = None) -> tuple[int, int]:
    """(beats per bar, index of the first downbeat) of ``beats`` from the bass of the song's log-Mel ``mel``, as
    the rhythm channels' bar coordinate has them (:func:`core.features.rhythm.estimate_bars`): the meter it
    picks, or, for a given ``beats_per_bar``, that meter's downbeat phase. 4/4 (or the meter given) from beat 0
    without a mel."""
    b = _clean(beats)
    if beats_per_bar is not None:
        beats_per_bar = check_meter(beats_per_bar)
    if mel is None:
        return beats_per_bar or 4, 0
    from core.features.audio import AUDIO_FPS
    from core.features.rhythm import METERS as TRACK_METERS
    from core.features.rhythm import _flux, bass_bands, estimate_bars
    onset = _flux(np.asarray(mel, dtype=np.float64)[:, :bass_bands()])
    meters = (beats_per_bar,) if beats_per_bar else TRACK_METERS
    return estimate_bars(b, onset, AUDIO_FPS, meters)


# --- a correction's beats ---------------------------------------------------------------------------------
def _ratio(bpm: float, tracked_bpm: float | None) -> tuple[str, int] | None:
    """("keep" | "split" | "every", n) when ``bpm`` is within tolerance of the tracked tempo, n times it or
    1/n of it (n = 2, 3, 4); else None."""
    if tracked_bpm is None:
        return None
    r = bpm / tracked_bpm
    for n in (1, 2, 3, 4):
        if abs(r / n - 1.0) <= RATIO_TOLERANCE:
            return ("keep", 1) if n == 1 else ("split", n)
        if abs(r * n - 1.0) <= RATIO_TOLERANCE:
            return "every", n
    return None


def corrected_beats(tracked_beats, bpm: float, duration: float, anchor: int = 0) -> np.ndarray:
    """The song's beats at ``bpm`` over ``[0, duration]`` seconds (the editor's tempo field and
    ``mofusion sample --bpm``).

    Where ``bpm`` is the tracked tempo (within 4 %), n times it or 1/n of it (n = 2, 3, 4: a halving, a doubling,
    a tap at the dancer's level), the tracked beats keep their timing, tempo changes inside the song included:
    the same beats, each interval split in n, or every n-th beat from the beat ``anchor`` (a downbeat, so that a
    halved 4/4 keeps beats 1 and 3). Any other tempo is a regular grid whose phase puts the most tracked beats
    on it (within a tenth of a beat), or starts at 0 without tracked beats."""
    bpm = check_bpm(bpm)
    if not (math.isfinite(duration) and duration > 0):
        raise TempoError(f"the song's duration must be a positive number of seconds, got {duration!r}")
    b = _clean(tracked_beats)
    b = b[(b >= 0) & (b <= duration)]
    how = _ratio(bpm, tempo_of(b))
    if how is not None:
        kind, n = how
        if kind == "keep":
            return b
        if kind == "every":
            return b[int(anchor) % n::n]
        frac = np.arange(n) / n
        inner = (b[:-1, None] + np.diff(b)[:, None] * frac[None, :]).reshape(-1)
        step = (b[-1] - b[-2]) / n
        tail = b[-1] + step * np.arange(0, int((duration - b[-1]) / step) + 1)
        head_step = (b[1] - b[0]) / n
        head = b[0] - head_step * np.arange(int(b[0] / head_step), 0, -1)
        return np.concatenate([head, inner, tail])
    period = 60.0 / bpm
    phase = 0.0
    if b.size:
        # the phase (mod the period) that most tracked beats agree with, averaged over those beats
        ph = np.mod(b, period)
        near = np.abs((ph[:, None] - ph[None, :] + period / 2) % period - period / 2) <= 0.1 * period
        best = int(np.argmax(near.sum(axis=1)))
        agree = ph[near[best]]
        offs = (agree - ph[best] + period / 2) % period - period / 2
        phase = float((ph[best] + offs.mean()) % period)
    return phase + period * np.arange(int(np.floor((duration - phase) / period + 1e-9)) + 1)


def retimed_music(music, beats, beats_per_bar: int | None = None):
    """A copy of ``music`` (a ``core.pipeline.MusicCondition``) whose beats are ``beats``: its rhythm track's beat
    and bar coordinates are made again from them (in ``beats_per_bar``, or the meter estimated from the song's
    bass), its other columns (onset, MFCC, chroma) are the song's as they were."""
    if music is None:
        return None
    beats = np.asarray(beats, dtype=np.float64)
    track = getattr(music, "track", None)
    if track is not None:
        from core.features.rhythm import BAR, BEAT, TRACK_FPS, beat_coordinate
        track = np.array(track, dtype=np.float32, copy=True)
        meter, downbeat = meter_of(beats, music.mel, beats_per_bar)
        coordinate = beat_coordinate(np.arange(track.shape[0]) / TRACK_FPS, beats)
        track[:, BEAT] = coordinate
        track[:, BAR] = (coordinate - downbeat) / meter
    return dataclasses.replace(music, beats=beats, track=track, clip=None)


class SongTempo:
    """A song's tempo and beats with the user's correction applied, worked out once (the model keeps one per
    song, style and correction). ``audio`` is the editor's ``AudioData`` (its ``beats``, ``levels``, ``duration``
    and ``music``); ``style`` the style the prompt names: the tracked beats are at its level
    (``AudioData.beats_at``), unless there is a correction, whose own ``style`` holds them where they were."""

    def __init__(self, audio, correction: TempoCorrection | None, style: str | None = None):
        self.audio = audio
        self.correction = correction
        self.style = correction.style if correction is not None else style
        at = getattr(audio, "beats_at", None)
        self._tracked_beats = at(self.style) if at is not None else audio.beats
        self._tracked: Tempo | None = None
        self._beats: np.ndarray | None = None
        self._music = None
        self._shown: Tempo | None = None

    @property
    def _mel(self):
        music = getattr(self.audio, "music", None)
        return None if music is None else getattr(music, "mel", None)

    @property
    def releveled(self) -> bool:
        """Whether the tracked beats are another level's than those the song's music condition came with."""
        return self._tracked_beats is not self.audio.beats

    @property
    def tracked(self) -> Tempo:
        """The tempo of the tracked beats (at the style's level)."""
        if self._tracked is None:
            beats = _clean(self._tracked_beats)
            bpm = tempo_of(beats)
            meter, downbeat = meter_of(beats, self._mel) if bpm is not None else (4, 0)
            self._tracked = Tempo(bpm, meter, downbeat)
        return self._tracked

    @property
    def beats(self) -> np.ndarray:
        """The beats everything uses: the tracked ones, or the correction's (read-only)."""
        if self._beats is None:
            if self.correction is None:
                b = np.array(self._tracked_beats, dtype=np.float64, copy=True)
            else:
                b = corrected_beats(self._tracked_beats, self.correction.bpm, max(self.audio.duration, 1e-3),
                                    anchor=self.tracked.downbeat)
            b.setflags(write=False)
            self._beats = b
        return self._beats

    @property
    def tempo(self) -> Tempo:
        """What the controls show: the correction, else the tracked tempo."""
        if self._shown is None:
            c = self.correction
            if c is None:
                self._shown = self.tracked
            else:
                _, downbeat = meter_of(self.beats, self._mel, c.beats_per_bar)
                self._shown = Tempo(c.bpm, c.beats_per_bar, downbeat, corrected=True)
        return self._shown

    @property
    def music(self):
        """The music condition a request is made with: the song's own, or one retimed to the correction or to the
        style's level (numpy only: the rhythm track's beat and bar columns made again, no audio analysed)."""
        music = getattr(self.audio, "music", None)
        if music is None or (self.correction is None and not self.releveled):
            return music
        if self._music is None:
            meter = self.correction.beats_per_bar if self.correction is not None else None
            self._music = retimed_music(music, self.beats, meter)
        return self._music


# --- tapping ----------------------------------------------------------------------------------------------
class TapTempo:
    """Taps along with the music: the tempo is 60 over the mean interval of the last :data:`TAP_KEEP` taps;
    a pause of :data:`TAP_RESET_S` starts again."""

    def __init__(self):
        self.times: list[float] = []

    def tap(self, t: float) -> float | None:
        """A tap at ``t`` seconds (any monotonic clock); the tempo so far, or None after the first tap."""
        t = float(t)
        if self.times and (t - self.times[-1] > TAP_RESET_S or t <= self.times[-1]):
            self.times = []
        self.times = (self.times + [t])[-TAP_KEEP:]
        if len(self.times) < 2:
            return None
        interval = (self.times[-1] - self.times[0]) / (len(self.times) - 1)
        return min(max(60.0 / interval, MIN_BPM), MAX_BPM)


def halved(tempo: Tempo) -> TempoCorrection:
    return TempoCorrection(max(tempo.bpm / 2.0, MIN_BPM), tempo.beats_per_bar)


def doubled(tempo: Tempo) -> TempoCorrection:
    return TempoCorrection(min(tempo.bpm * 2.0, MAX_BPM), tempo.beats_per_bar)
