"""Beats and onsets for the timeline, the beat grid and the metrics.

The beats feed the rhythm channels (:mod:`core.features.rhythm`) and the tempo lock. ``beat_times`` /
``song_tempo`` choose the tempo at a dancer's level and track beats at it (:mod:`core.features.tempo`) on an
onset envelope computed in bounded memory; ``tempo_map_beats`` reads exact beat times from a MIDI tempo map
(e.g. a song's ``notes.mid``).
"""
from __future__ import annotations

import math
import os

import numpy as np

from core.limits import BEATS, MIDI_BYTES, SMALL_FILE_BYTES, check_declared, check_file_size
from core.regular_files import read_json

from .audio import AudioError, _check_mono, _mel_power

# Onsets/beats use a finer hop and a shorter window than the model's mel (16 ms hop, 64 ms window at 16 kHz):
# librosa's default (2048-sample window, its centring shift) puts beats 30-45 ms after the attacks of a click
# train; this envelope, delayed by one frame, puts them within 2 ms (tests/features/test_beats.py checks it).
BEAT_HOP = 256
BEAT_N_FFT = 1024
BEAT_N_MELS = 128
_ENVELOPE_DELAY_FRAMES = 1


def _onset_strength(y: np.ndarray, sr: int, hop: int) -> np.ndarray:
    """Spectral flux of the dB mel spectrogram (librosa.onset.onset_strength, mean over bands), from a mel
    spectrogram computed in chunks; index i is time i * hop / sr."""
    return onset_from_power(_mel_power(y, sr, BEAT_N_FFT, hop, BEAT_N_MELS, 0.0, sr / 2.0), sr, hop)


def onset_from_power(power: np.ndarray, sr: int, hop: int) -> np.ndarray:
    """:func:`_onset_strength` from its mel power spectrogram ``(BEAT_N_MELS, T)`` (the live listener keeps the
    power frames it has computed and passes its last seconds' here). librosa 0.11's ``power_to_db`` and
    ``onset.onset_strength(S=db, center=False)`` (lag 1, the mean over bands) step for step in numpy, so that
    live mode needs no librosa, numba or scipy.signal in the window (``tests/features/test_tempogram.py``)."""
    db = 10.0 * np.log10(np.maximum(1e-10, np.asarray(power)))         # power_to_db: ref 1 (0 dB), amin 1e-10
    db = np.maximum(db, db.max() - 80.0)                                 # top_db 80
    db = np.atleast_2d(db)
    flux = np.maximum(0.0, db[..., 1:] - db[..., :-1])                  # lag 1, no reference filter
    env = np.pad(np.mean(flux, axis=-2), (1, 0), mode="constant")      # the mean over bands; the lag's frame
    d = _ENVELOPE_DELAY_FRAMES
    return np.concatenate([np.zeros(d, np.float32), env[: max(len(env) - d, 0)]]).astype(np.float32)


def onset_envelope(samples, sr: int, hop: int = BEAT_HOP) -> tuple[np.ndarray, np.ndarray]:
    """(times in seconds, onset strength normalised to a maximum of 1) for drawing on the timeline.

    An empty or silent signal gives a strength of all zeros.
    """
    y = _check_mono(samples)
    strength = _onset_strength(y, sr, hop)
    top = float(strength.max()) if strength.size else 0.0
    if top > 0:
        strength = strength / top
    times = np.arange(len(strength), dtype=np.float64) * hop / sr
    return times, strength.astype(np.float32)


def beat_times(samples, sr: int = 16000, hop: int = BEAT_HOP, style: str | None = None,
               reference_bpm: float | None = None) -> np.ndarray:
    """Beat times in seconds at a dancer's level (:func:`core.features.tempo.estimate_tempo`: no octave folding,
    the level near ``style``'s tempo when one is given); empty for silence or clips too short to track."""
    return BeatAnalysis(samples, sr, hop).beats(style, reference_bpm)


def song_tempo(samples, sr: int = 16000, hop: int = BEAT_HOP, style: str | None = None,
               reference_bpm: float | None = None):
    """The song's :class:`core.features.tempo.TempoEstimate` (tempo, meter, beats), or None for silence, a NaN
    signal or a clip too short to hold two beats."""
    return BeatAnalysis(samples, sr, hop).tempo(style, reference_bpm)


def beats_by_style(samples, sr: int = 16000, hop: int = BEAT_HOP, styles=None) -> dict[str | None, np.ndarray]:
    """:func:`beat_times` without a style (key None) and at each of ``styles`` (default: every style of
    :data:`core.features.tempo.STYLE_TEMPO_PRIOR`), from one onset envelope and one tempo salience
    (:class:`BeatAnalysis`): the beats a song has whatever style its prompt names."""
    from .tempo import STYLE_TEMPO_PRIOR

    styles = tuple(STYLE_TEMPO_PRIOR) if styles is None else tuple(styles)
    analysis = BeatAnalysis(samples, sr, hop)
    return {s: analysis.beats(s) for s in (None, *styles)}


class BeatAnalysis:
    """A clip's tempo and beats at any style's level from one analysis of its audio: the onset envelope (a mel
    STFT of the whole clip) and the tempo salience (:class:`core.features.tempo.Levels`: two tempograms) are made
    on first use and kept, and each distinct level is tracked once. The beats at a second style's level then cost
    the choice of its level and its tracking (tens of ms for a 2.5-minute song), not the 0.5-0.9 s of analysis.
    The samples are read when first needed and must not change after that."""

    def __init__(self, samples, sr: int = 16000, hop: int = BEAT_HOP):
        self.samples, self.sr, self.hop = samples, int(sr), int(hop)
        self._levels = None
        self._analysed = False

    @property
    def levels(self):
        """The envelope's :class:`core.features.tempo.Levels`; None for silence, a NaN signal or a clip too
        short to track."""
        if not self._analysed:
            from .tempo import Levels
            env = _beat_envelope(self.samples, self.sr, self.hop)
            self._levels = None if env is None else Levels(env, self.sr / self.hop)
            self._analysed = True
        return self._levels

    def tempo(self, style: str | None = None, reference_bpm: float | None = None):
        """:func:`song_tempo` of the clip at ``style``'s level (or ``reference_bpm``'s)."""
        levels = self.levels
        return None if levels is None else levels.estimate(style, reference_bpm)

    def beats(self, style: str | None = None, reference_bpm: float | None = None) -> np.ndarray:
        """:func:`beat_times` of the clip at ``style``'s level (or ``reference_bpm``'s)."""
        est = self.tempo(style, reference_bpm)
        return est.beats if est is not None else np.zeros(0, dtype=np.float64)


def clip_analysis(clip) -> BeatAnalysis:
    """``clip``'s (a :class:`core.features.audio.AudioClip`) :class:`BeatAnalysis`, made on first use and kept with
    the clip: the beats at a second style's level (a prompt naming a style) reuse its onset envelope and tempo
    salience."""
    a = clip._beat_analysis
    if a is None or a.samples is not clip.samples or a.sr != clip.sr:
        a = clip._beat_analysis = BeatAnalysis(clip.samples, clip.sr)
    return a


def _beat_envelope(samples, sr: int, hop: int) -> np.ndarray | None:
    """The onset envelope the tempo is read on; None for a NaN signal, silence or a clip too short to track."""
    y = np.asarray(samples, dtype=np.float32)
    if y.ndim == 1 and not np.isfinite(y).all():
        return None                    # no sound to find a beat in (load_audio refuses such files by name)
    y = _check_mono(y)
    if len(y) < 2 * BEAT_N_FFT or float(np.max(np.abs(y))) < 1e-4:
        return None
    return _onset_strength(y, sr, hop)


def _tempo_segments(midi_path: str):
    """(ticks_per_beat, tick of each tempo change, microseconds per beat from there, end tick)."""
    import mido

    path = os.fspath(midi_path)
    if not os.path.isfile(path):
        raise AudioError(f"tempo map not found: {path}")
    # mido holds every event as an object (tens of bytes for 3-4 bytes of file): the size is checked first
    check_file_size(path, MIDI_BYTES, f"the tempo map {path}", AudioError)
    try:
        mid = mido.MidiFile(path)
    except MemoryError:
        raise AudioError(f"{path} is not a readable MIDI file (it declares impossibly large contents)") from None
    except Exception as exc:  # noqa: BLE001 - mido raises many types for damaged bytes; all mean "not MIDI"
        raise AudioError(f"{path} is not a readable MIDI file ({type(exc).__name__}: {str(exc)[:120]})") from None
    tpb = int(mid.ticks_per_beat)
    if tpb <= 0:
        raise AudioError(f"{path} uses SMPTE time division, which has no beats; a tempo map needs "
                         "ticks per beat")
    # Type 0/1: tempo events in any track apply to all; type 2 tracks are independent songs: use the first.
    tracks = mid.tracks[:1] if mid.type == 2 else mid.tracks
    events: list[tuple[int, int]] = []
    end_tick = 0
    for track in tracks:
        tick = 0
        for msg in track:
            tick += msg.time
            if msg.type == "set_tempo":
                events.append((tick, int(msg.tempo)))
        end_tick = max(end_tick, tick)
    events.sort(key=lambda e: e[0])  # stable: of two changes at one tick the later-listed one wins
    ticks, tempos = [0], [500000]  # MIDI default: 120 BPM until the first set_tempo
    for tick, tempo in events:
        if tempo <= 0:
            raise AudioError(f"{path} has an invalid tempo ({tempo} microseconds per beat) at tick {tick}")
        if tick == ticks[-1]:
            tempos[-1] = tempo
        else:
            ticks.append(tick)
            tempos.append(tempo)
    return tpb, np.asarray(ticks, np.int64), np.asarray(tempos, np.float64), end_tick


def tempo_map_beats(midi_path, duration: float | None = None) -> np.ndarray:
    """Exact beat (quarter-note) times in seconds from a MIDI file's tempo map.

    Every ``set_tempo`` event and the file's ticks-per-beat are honoured. Beats run up to ``duration``
    seconds when given (the last tempo continues past the MIDI's end, e.g. to the audio's length), else up to
    the MIDI's last event.
    """
    if duration is not None and not math.isfinite(duration):
        raise ValueError(f"duration must be a finite number of seconds, got {duration}")
    tpb, ticks, tempos, end_tick = _tempo_segments(midi_path)
    # Seconds at the start of each tempo segment.
    sec_per_tick = tempos / 1e6 / tpb
    starts = np.concatenate([[0.0], np.cumsum(np.diff(ticks) * sec_per_tick[:-1])])
    if duration is None:
        i = np.searchsorted(ticks, end_tick, side="right") - 1
        duration = float(starts[i] + (end_tick - ticks[i]) * sec_per_tick[i])
    elif duration < 0:
        raise ValueError(f"duration must be >= 0 seconds, got {duration}")
    # Ticks at the duration, to know how many beats to make.
    j = np.searchsorted(starts, duration, side="right") - 1
    last_tick = ticks[j] + (duration - starts[j]) / sec_per_tick[j]
    n_beats = math.floor(last_tick / tpb + 1e-9) + 1
    check_declared(n_beats, BEATS, f"{os.fspath(midi_path)}: the number of beats its tempo map gives over "
                   f"{duration:.1f} s", AudioError)
    beat_ticks = np.arange(0, n_beats, dtype=np.int64) * tpb
    seg = np.searchsorted(ticks, beat_ticks, side="right") - 1
    times = starts[seg] + (beat_ticks - ticks[seg]) * sec_per_tick[seg]
    return times[times <= duration + 1e-9]


def read_beats_json(path) -> np.ndarray:
    """Beat times in seconds from a ``<song>.beats.json`` sidecar: ``{"beats_seconds": [...]}`` (or
    ``"beats"``) or a plain list; at most ``BEATS`` finite, non-negative, non-decreasing times.

    Raises :class:`AudioError` naming the file and the problem (its size is checked before it is read).
    """
    path = os.fspath(path)

    def fail(m: str) -> AudioError:
        return AudioError(f"{path}: {m}")

    doc = read_json(path, "the beat file", fail, SMALL_FILE_BYTES)
    beats = doc.get("beats_seconds", doc.get("beats")) if isinstance(doc, dict) else doc
    if not isinstance(beats, list):
        raise fail('expected a list of beat times in seconds, or {"beats_seconds": [...]}')
    check_declared(len(beats), BEATS, "the number of beats", fail, "beats")
    bad = next((i for i, b in enumerate(beats) if isinstance(b, bool) or not isinstance(b, (int, float))), None)
    if bad is not None:
        raise fail(f"beat {bad} is {repr(beats[bad])[:40]}, not a number of seconds")
    try:
        times = np.asarray(beats, dtype=np.float64)
    except OverflowError:
        raise fail("a beat time is too large a number") from None
    if not np.isfinite(times).all():
        raise fail("the beat times contain NaN or infinite values")
    if (times < 0).any():
        raise fail(f"beat {int(np.argmax(times < 0))} is at a negative time")
    if (np.diff(times) < 0).any():
        raise fail(f"beat times must not go backwards (beat {int(np.argmax(np.diff(times) < 0)) + 1})")
    return times
