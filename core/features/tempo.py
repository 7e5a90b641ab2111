"""The song's tempo at the level a dancer steps to, and beats that follow it through the song.

librosa's tracker alone folds every tempo into about 100-160 BPM (its log-normal prior at 120 BPM): a ballroom
song slowed to 70 BPM came out at 140, one sped up to 213 at 106, and the tempo lock then followed the wrong
clock. Here the tempo is chosen in three steps, each stretch-invariant where the music allows it:

1. **Salience** (:func:`tempo_salience`): the product of the autocorrelation and the Fourier tempogram of the
   onset envelope, averaged over the song, on a log-tempo grid (15-960 BPM), each divided by its own running
   median over an octave. The product suppresses the autocorrelation's sub-harmonics (half, third of the tempo)
   and the Fourier's harmonics (double, triple); the division removes the envelope's roll-off with modulation
   frequency, which otherwise favours slow pulses in absolute BPM and breaks stretch invariance.
2. **Level** (:func:`choose_level`): the strongest pulse is often a subdivision (rock's eighths, a waltz's
   quavers). With a style (its reference tempo: a dancer's convention, :data:`STYLE_TEMPO_PRIOR`), the level is
   the octave of that pulse nearest the reference (a slowed waltz stays a slow waltz), unless an octave of the
   music's own level lies within :data:`STYLE_TOLERANCE` of the reference. Without one, the level is
   read from the music's own hierarchy, never from its absolute tempo inside :data:`TEMPO_RANGE`, so that it
   keeps its octave when the song is played slower or faster: the strong pulses are the strongest and the
   octaves below it that hold :data:`SUBDIVISION_SHARE` of its salience (eighths and sixteenths often rival each
   other; each octave read at its own peak, within 3 % of the half); the first pulse below them, the more
   salient of their half and their third, is the beat when it is a peak at all (:data:`BEAT_PROMINENCE`) that
   holds a share of theirs (:data:`BEAT_SHARE`). From there the level walks down by halves while the slower
   pulse is itself a clear peak (:data:`LEVEL_PROMINENCE` times its octave's median, and :data:`LEVEL_SHARE` of
   the faster pulse's salience); or while the slower pulse is a peak (:data:`TRIPLE_PROMINENCE`) and the beats it would give are
   grouped in threes: the music accents every third of them more than every second (:data:`TRIPLE_EVIDENCE`,
   read on a Fourier tempogram of :data:`METER_SECONDS`, where a bar of 2-3 s has several cycles). A waltz's
   crotchet stands out less than a duple song's crotchet (1.0-3.9 times its octave's floor in the ballroom
   waltzes slowed 0.8x, where the duple walk asks 2.2), so without its bar a slowed waltz was read at its
   quavers. A slow song's crotchet can stand out less than a fast song's minim (1.3 times its floor in a 95 BPM
   rock song slowed to 57, 2.1 for a 140 BPM one's half at 210): no prominence threshold tells them apart, the
   band of strong pulses above them does.
3. **Beats** (:func:`track_beats`): a local tempo per frame (the salience peak within a third of an octave of
   the song's level, over an 8 s window, median-smoothed), then librosa's dynamic-programming tracker at that
   time-varying tempo, so a song that changes tempo is followed without octave jumps.

Measured on songs with exact tempo maps, stretched 0.6-1.5x, and on the ballroom pairs at 0.8x / 1.25x:
``bench/tempo.py`` (report in ``bench/reports/tempo.md``).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from .style_tempo import STYLE_METER, STYLE_TEMPO_PRIOR

TEMPO_RANGE = (45.0, 300.0)      # BPM a beat may have (a 95 BPM song at 0.6x is 57 BPM, a 190 one at 1.5x 285)
GRID_BPM = (15.0, 960.0)         # salience grid: two octaves beyond the range each way, for the levels' harmonics
BINS_PER_OCTAVE = 160
WHITEN_FLOOR = 1e-3               # the whitened floor's least share of the peak (see _whiten)
TEMPOGRAM_SECONDS = 8.0
MIN_SECONDS = 1.0                # a shorter clip has no tempo to speak of (two beats at 120 BPM)
LIVE_TOP_BPM = 240.0             # a few seconds of the past hold no bar to tell eighths from a fast beat: the live
#                                  level stays below this (4 s windows of the sectoid songs at 1x: 73 % within 4 %
#                                  of their maps with it, 26 % with the song's 300; bench/reports/tempo.md)
DOUBLE_SHARE = 0.8               # live, no style: the double tempo wins where its comb holds this share of the
#                                  tempo's sound (on a few seconds of a click track the level can fall an octave)
PHASE_STEP = 0.25                # frames between the beat phases a comb tries
SUBDIVISION_SHARE = 0.85         # without a style: octaves below the strongest pulse holding this share of its
#                                  salience are subdivisions too (a 95 BPM song's eighths and sixteenths: 0.88-1.0;
#                                  a 140 BPM song's crotchet under its eighths, 0.70-0.81, is not)
BEAT_PROMINENCE = 1.2            # ... and the first pulse below them is the beat when it stands this far above
#                                  its octave's floor (1 is no peak)
BEAT_SHARE = 0.25                # ... and holds this share of the strongest pulse's salience (a 95 BPM song's
#                                  crotchet under its eighths: 0.35-0.45; a click train's half, 0.03-0.16, stands
#                                  far above a floor near zero)
BEAT_ACCENT = 1.5                # a slower pulse is a beat or a level only where the long-window Fourier tempogram
#                                  accents it this far above its floor (the sectoid songs' beats at 0.6-1.5x:
#                                  1.9-5.2; a click train's half, 0.8-1.3)
LEVEL_PROMINENCE = 2.2           # a slower pulse counts as a level when it stands this far above its octave
LEVEL_SHARE = 0.35               # ... and has at least this share of the faster pulse's salience (a clean click
#                                  train's floor is near zero, where any ripple "stands out")
LOCAL_OCTAVES = 0.45             # the local tempo stays within this of the song's level (x0.73-1.37: a change
#                                  from 100 to 130 BPM is followed; a jump to the double or half is not)
LOCAL_STEP_S = 0.25             # the local tempo is read every quarter second (memory: a 5-min song, 1200 columns)
STYLE_WINDOW_OCTAVES = 4.0       # with a style: the strongest pulse within +-2 octaves of the reference
STYLE_TOLERANCE = 0.15           # ... unless an octave of the level the music gives alone lies this close to it
#                                  (the strict-tempo range widened by 10 %): two waltzes' strongest pulse is three
#                                  to a beat (263 BPM for 87), whose octave nearest the reference is 66
METER_SECONDS = 16.0             # the bar's accent is read on a longer window than the salience (6+ bars)
TRIPLE_PROMINENCE = 1.4          # a slower pulse grouped in threes counts as a level when it is a peak at all
#                                  (1 is no peak); the ballroom pairs' results hold for 1.2-1.6
TRIPLE_EVIDENCE = 1.1            # ... and its accent every three beats is this much stronger than every two and
#                                  than none (bar / half-bar at the dancer's level: the duple songs 0.28-0.94, the
#                                  waltzes' median 1.49; bench/tempo.py's results hold for 1.05-1.3)



@dataclass(frozen=True)
class Salience:
    """A song's tempo salience on a log-BPM grid, plus what the local tempo needs."""

    grid: np.ndarray                 # BPM, log-spaced
    values: np.ndarray               # whitened ACF x DFT salience, averaged over the song (1 = no peak)
    meter: np.ndarray = field(repr=False)        # whitened DFT over METER_SECONDS windows (the bars' accents;
    #                                              zeros for a clip shorter than that: no meter evidence)
    local_grid: np.ndarray = field(repr=False)   # BPM of the local salience's rows (the tempo range and a bit)
    local: np.ndarray = field(repr=False)        # (local grid, columns) ACF x DFT every LOCAL_STEP_S
    local_times: np.ndarray = field(repr=False)  # seconds of the columns

    def at(self, bpm: float) -> float:
        """The salience at ``bpm``, the largest within +-2 % (a peak between grid points is not missed)."""
        sel = np.abs(np.log2(self.grid / bpm)) <= np.log2(1.02)
        return float(self.values[sel].max()) if sel.any() else 0.0

    def meter_at(self, bpm: float) -> float:
        """The long-window Fourier tempogram at ``bpm`` (1 = no periodic accent), the largest within +-2 %."""
        sel = np.abs(np.log2(self.grid / bpm)) <= np.log2(1.02)
        return float(self.meter[sel].max()) if sel.any() else 0.0

    def grouped_in_threes(self, bpm: float) -> bool:
        """Whether beats at ``bpm`` are accented every third (a 3/4 bar) more than every second: the long-window
        Fourier tempogram at a third of the tempo stands :data:`TRIPLE_EVIDENCE` times above that at half of it and
        above no accent at all (1: a click train's whitened floor, where ripples are all there is)."""
        return self.meter_at(bpm / 3) >= TRIPLE_EVIDENCE * max(self.meter_at(bpm / 2), 1.0)

    def accented(self, bpm: float) -> bool:
        """Whether the music accents a pulse at ``bpm`` over the long window (:data:`BEAT_ACCENT`); True where the
        clip is too short to tell. A click train's half has every lag of the autocorrelation behind it but no
        accent of its own: read as the beat, a metronome at 120 BPM was taken for 60."""
        return not self.meter.any() or self.meter_at(bpm) >= BEAT_ACCENT

    def peak_near(self, bpm: float, octaves: float = 0.04) -> float:
        """The grid tempo of the strongest salience within ``octaves`` of ``bpm``."""
        sel = np.abs(np.log2(self.grid / bpm)) <= octaves
        if not sel.any():
            return float(bpm)
        return float(self.grid[sel][np.argmax(self.values[sel])])


def _whiten(s: np.ndarray) -> np.ndarray:
    from scipy.ndimage import median_filter
    # the floor is kept above a share of the peak: a clean click train's floor between its harmonics is near zero,
    # where any rounding ripple would stand out a trillion times (a 120 BPM metronome was read at 60)
    floor = median_filter(s, size=BINS_PER_OCTAVE, mode="nearest")
    return s / np.maximum(floor, max(WHITEN_FLOOR * float(s.max(initial=0.0)), 1e-12))


def tempo_salience(envelope: np.ndarray, fps: float) -> Salience | None:
    """The salience of an onset envelope at ``fps`` frames per second; None when it holds no onsets."""
    from .tempogram import autocorrelation_tempogram, centred_stft, fourier_tempo_frequencies, fourier_tempogram

    env = np.asarray(envelope, dtype=np.float64)
    if env.size < MIN_SECONDS * fps or not np.isfinite(env).all() or float(env.max(initial=0.0)) <= 0.0:
        return None
    n_grid = int(round(np.log2(GRID_BPM[1] / GRID_BPM[0]) * BINS_PER_OCTAVE)) + 1
    grid = np.geomspace(GRID_BPM[0], GRID_BPM[1], n_grid)
    win = min(int(round(TEMPOGRAM_SECONDS * fps)), env.size)     # a clip shorter than the window: all of it
    # librosa's tempograms in numpy (core.features.tempogram): lags in onset frames, frequencies in BPM
    acf = np.maximum(autocorrelation_tempogram(env, win), 0.0)
    dft = np.abs(fourier_tempogram(env, win))
    freqs = fourier_tempo_frequencies(fps, win)
    lag_axis = np.arange(acf.shape[0])

    def acf_at(bpm, col):
        return np.interp(60.0 * fps / bpm, lag_axis, col, right=0.0)

    values = _whiten(acf_at(grid, acf.mean(axis=1))) * _whiten(np.interp(grid, freqs, dft.mean(axis=1)))
    # the bars' accents: a longer window resolves a 20-30 BPM bar (the 8 s one has it in its third bin); read every
    # LOCAL_STEP_S, as only its mean over the song is kept. A clip shorter than the window (the live input's past)
    # holds too few bars to tell a meter: no evidence
    long_win = int(round(METER_SECONDS * fps))
    meter = np.zeros_like(grid)
    if env.size >= long_win:
        stft = centred_stft(env, long_win, max(1, int(round(LOCAL_STEP_S * fps))))
        meter = _whiten(np.interp(grid, np.fft.rfftfreq(long_win, 1.0 / fps) * 60.0, np.abs(stft).mean(axis=1)))
    lo, hi = TEMPO_RANGE[0] / 2 ** LOCAL_OCTAVES, TEMPO_RANGE[1] * 2 ** LOCAL_OCTAVES
    local_grid = grid[(grid >= lo) & (grid <= hi)]
    n = min(acf.shape[1], dft.shape[1])
    cols = np.arange(0, n, max(1, int(round(LOCAL_STEP_S * fps))))
    local = np.stack([acf_at(local_grid, acf[:, j]) * np.interp(local_grid, freqs, dft[:, j]) for j in cols], axis=1)
    return Salience(grid=grid, values=values, meter=meter, local_grid=local_grid, local=local,
                    local_times=cols / fps)


def choose_level(sal: Salience, reference_bpm: float | None = None, top: float | None = None) -> float:
    """The song's tempo (BPM) at a dancer's level; see the module docstring. ``top`` (default the top of
    :data:`TEMPO_RANGE`) is the fastest level the music alone may give."""
    g, v = sal.grid, sal.values
    lo = TEMPO_RANGE[0]
    if reference_bpm is not None:
        own = choose_level(sal, None, top)
        nearest = min((own * 2.0 ** k for k in range(-3, 4)), key=lambda b: abs(np.log2(b / reference_bpm)))
        if abs(np.log2(nearest / reference_bpm)) <= np.log2(1.0 + STYLE_TOLERANCE):
            return sal.peak_near(nearest)
        half = STYLE_WINDOW_OCTAVES / 2
        sel = np.abs(np.log2(g / reference_bpm)) <= half
        strongest = float(g[sel][np.argmax(v[sel])])
        levels = [strongest * 2.0 ** k for k in range(-3, 4)]
        level = min(levels, key=lambda b: abs(np.log2(b / reference_bpm)))
        return sal.peak_near(level)
    level = _beat_below_subdivisions(sal, TEMPO_RANGE[1] if top is None else top)
    while level / 2 >= lo:
        slower = sal.at(level / 2)
        duple = slower >= LEVEL_PROMINENCE and slower >= LEVEL_SHARE * sal.at(level) and sal.accented(level / 2)
        if not (duple or (slower >= TRIPLE_PROMINENCE and sal.grouped_in_threes(level / 2))):
            break
        level /= 2
    return sal.peak_near(level)


def _beat_below_subdivisions(sal: Salience, hi: float) -> float:
    """The first pulse below the band of strong pulses (the strongest and the octaves below it as strong): the
    more salient of its half and its third that is a peak holding a share of theirs; else the band's slowest;
    halved into the range."""
    g, v = sal.grid, sal.values
    lo = TEMPO_RANGE[0]
    sel = (g >= lo) & (g <= 2 * hi)
    strongest = float(g[sel][np.argmax(v[sel])])
    top = sal.at(strongest)
    slowest = strongest
    # the band's next octave is read at its own peak near the half, where the walk steps to: a song's crotchet is
    # rarely at exactly half its eighths' peak (a cha-cha slowed 0.8x: 91.3 under 187.5, 2.6 % off), and read at
    # the exact half it fell out of the band at that one rate only (the tempo lock then a level off). The beat
    # below stays read at the exact half or third: read at its peak, 4 s live windows' broad peaks lost 5 % of
    # two sectoid songs' windows (bench/reports/tempo.md)
    while slowest / 2 >= lo:
        octave = sal.peak_near(slowest / 2)
        if sal.at(octave) < SUBDIVISION_SHARE * top:
            break
        slowest = octave
    beats = [slowest / k for k in (2, 3) if slowest / k >= lo and sal.at(slowest / k) >= BEAT_PROMINENCE
             and sal.at(slowest / k) >= BEAT_SHARE * top and sal.accented(slowest / k)]
    level = max(beats, key=sal.at) if beats else slowest
    while level > hi:
        level /= 2
    return level


def comb(x: np.ndarray, p: float, peaks: np.ndarray | None = None) -> np.ndarray:
    """For each phase (in steps of :data:`PHASE_STEP` frames back from the window's end) the mean, over the teeth
    of a comb of period ``p`` frames, of the envelope's largest value within a frame of the tooth. ``peaks``:
    :func:`comb_peaks` of ``x``, for a caller trying many periods on one envelope."""
    n = x.size
    phases = np.arange(0.0, p, PHASE_STEP)
    m = int((n - 2) // p)
    teeth = np.rint((n - 1 - phases[:, None]) - p * np.arange(m)[None, :]).astype(np.int64)
    ok = (teeth >= 1) & (teeth < n - 1)
    t = np.clip(teeth, 1, n - 2)
    v = (comb_peaks(x) if peaks is None else peaks)[t] * ok
    return v.sum(axis=1) / np.maximum(ok.sum(axis=1), 1)


def comb_peaks(x: np.ndarray) -> np.ndarray:
    """``x``'s largest value within a frame of each frame (the ends as they are: a tooth never lands there)."""
    y = x.copy()
    if x.size >= 3:
        y[1:-1] = np.maximum(np.maximum(x[:-2], x[1:-1]), x[2:])
    return y


def double_on_a_comb(x: np.ndarray, fps: float, bpm: float, top: float = LIVE_TOP_BPM) -> float:
    """``bpm``, or its double where that stays at most ``top`` and its comb on the envelope ``x`` holds
    :data:`DOUBLE_SHARE` of the tempo's sound (a 150 BPM click is not 75)."""
    if 2 * bpm <= top and comb(x, fps * 30.0 / bpm).max() >= DOUBLE_SHARE * comb(x, fps * 60.0 / bpm).max():
        return 2 * bpm
    return bpm


def local_tempo(sal: Salience, bpm: float, times: np.ndarray) -> np.ndarray:
    """At ``times`` (s), the salience peak within :data:`LOCAL_OCTAVES` of ``bpm``, median-smoothed over one
    tempogram window."""
    from scipy.ndimage import median_filter
    sel = np.abs(np.log2(sal.local_grid / bpm)) <= LOCAL_OCTAVES
    g = sal.local_grid[sel]
    if not g.size:
        return np.full(np.shape(times), float(bpm))
    # a prior that keeps the local peak at the song's level when two are close (a flat top, falling off at
    # the window's edges), so that a fill or a break does not pull the beat to a neighbouring pulse
    w = np.exp(-0.5 * (np.log2(g / bpm) / (LOCAL_OCTAVES / 2)) ** 2)
    loc = sal.local[sel] * w[:, None]
    if not loc.shape[1]:
        return np.full(np.shape(times), float(bpm))
    per = median_filter(g[np.argmax(loc, axis=0)], size=int(round(TEMPOGRAM_SECONDS / LOCAL_STEP_S)) | 1,
                        mode="nearest")
    return np.interp(times, sal.local_times, per)


def track_beats(envelope: np.ndarray, fps: float, tempo: np.ndarray | float) -> np.ndarray:
    """Beat times (s) from librosa's dynamic-programming tracker at ``tempo`` (BPM: one value, or one per
    frame of ``envelope``)."""
    import librosa

    env = np.asarray(envelope, dtype=np.float64)
    bpm = np.asarray(tempo, dtype=np.float64)
    if bpm.ndim:
        bpm = bpm[: env.size]
    _, frames = librosa.beat.beat_track(onset_envelope=env, sr=fps, hop_length=1, bpm=bpm, units="frames")
    return np.asarray(frames, dtype=np.float64) / fps


@dataclass(frozen=True)
class TempoEstimate:
    """A song's tempo and beats, as the app uses them (lock, grid, snapping, metrics)."""

    bpm: float                       # the song's tempo (the median of the local tempo over its beats)
    meter: int | None                # beats per bar when the style says it (a waltz: 3); None: from the bass
    beats: np.ndarray                # seconds

    @property
    def label(self) -> str:
        return f"{self.bpm:.1f} BPM" + (f", {self.meter}/4" if self.meter else "")


def estimate_tempo(envelope: np.ndarray, fps: float, style: str | None = None,
                   reference_bpm: float | None = None) -> TempoEstimate | None:
    """The tempo and beats of an onset envelope; None when it holds no usable pulse (silence).

    ``style`` (a key of :data:`STYLE_TEMPO_PRIOR`) or ``reference_bpm`` picks the metrical level near the style's
    tempo; with neither, the level comes from the music alone (:func:`choose_level`)."""
    return Levels(envelope, fps).estimate(style, reference_bpm)


def estimate_levels(envelope: np.ndarray, fps: float,
                    styles=tuple(STYLE_TEMPO_PRIOR)) -> dict[str | None, TempoEstimate | None]:
    """:func:`estimate_tempo` without a style (key None) and at each of ``styles``, from one salience: the
    styles whose level is the same share one tracking (what re-levels a song's beats when the prompt names a
    style, without analysing the audio again)."""
    levels = Levels(envelope, fps)
    return {style: levels.estimate(style) for style in (None, *styles)}


class Levels:
    """An onset envelope's tempo at any style's level: the salience (:func:`tempo_salience`, the costly part:
    two tempograms over the song) is made once, here, and each distinct level is tracked once, so the beats at a
    second style's level cost only the choice of its level, or nothing where it shares the first's."""

    def __init__(self, envelope: np.ndarray, fps: float):
        self.envelope, self.fps = envelope, float(fps)
        self.salience = tempo_salience(envelope, fps)
        self._tracked: dict[float, TempoEstimate | None] = {}

    def estimate(self, style: str | None = None, reference_bpm: float | None = None) -> TempoEstimate | None:
        """:func:`estimate_tempo` of the envelope at ``style``'s level (or ``reference_bpm``'s)."""
        sal = self.salience
        if sal is None:
            return None
        ref = reference_bpm if reference_bpm is not None else STYLE_TEMPO_PRIOR.get(style or "")
        level = choose_level(sal, ref)
        if level not in self._tracked:
            self._tracked[level] = _at_level(self.envelope, self.fps, sal, level, None)
        est = self._tracked[level]          # a copy of its beats: the caller may shift them in place
        return None if est is None else dataclasses.replace(est, meter=STYLE_METER.get(style or ""),
                                                            beats=est.beats.copy())


def _at_level(envelope: np.ndarray, fps: float, sal: Salience, level: float,
              style: str | None) -> TempoEstimate | None:
    per_frame = local_tempo(sal, level, np.arange(len(envelope)) / fps)
    beats = track_beats(envelope, fps, per_frame)
    if beats.size < 2:
        return None
    bpm = float(60.0 / np.median(np.diff(beats)))
    return TempoEstimate(bpm=bpm, meter=STYLE_METER.get(style or ""), beats=beats)
