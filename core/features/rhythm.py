"""Rhythm on the motion's frame grid: the music features that enter the U-Net beside ``x_t``.

Why: the paper lets cross-attention over a log-Mel find the beats by itself (Fig. 4); with 40 minutes of
ballroom and a CPU it did not (the bundled model danced alike at 60, 120 and 180 BPM). Timing is far easier to
learn as an input on the motion's own frames, as FACT's and EDGE's 35-d "baseline" features (onset strength,
MFCC, chroma, beat one-hots at one hop per motion frame) and Beat-It's distance to the nearest beat do.

Two steps, so that tempo augmentation (a crop played ``rate`` times as fast, song and motion together) reads
the same features a time-stretched song would give:

1. :func:`rhythm_track`: a song's rhythm at :data:`TRACK_FPS` on song time, ``(T, TRACK_DIM)``: the *beat
   coordinate* (fractional beat count, linear between the beats), the *bar coordinate* (the same in bars, meter
   and downbeat phase estimated from the bass, :func:`estimate_bars`), the onset strength (spectral flux of the
   model's log-Mel), 13 MFCC (DCT of the log-Mel, librosa's definition) and 12 chroma (an STFT's power folded
   onto pitch classes, normalised per frame). Onset and MFCC are standardised over the track.
2. :func:`rhythm_window`: the :data:`RHYTHM_DIM` model channels of ``n`` motion frames from song time ``start``,
   played ``rate`` times as fast: sin/cos of the beat and bar phases, the local tempo (log2 of BPM / 120, from
   the beat coordinate's slope, so a stretch changes it), a pulse at each beat (Gaussian, 50 ms), the onset,
   MFCC and chroma. Without beats (silence, a clip too short to track) the beat channels are zero.

Nothing here imports librosa or torch: the features are numpy on the model's own log-Mel and STFT.
"""
from __future__ import annotations

import numpy as np

from .audio import AUDIO_FPS, HOP, N_FFT, N_MELS, SR, log_mel

TRACK_FPS = 30.0
N_MFCC = 13
N_CHROMA = 12
BASS_HZ = 200.0               # bands below this carry the downbeats (kick, bass line)
PULSE_S = 0.05                # width of the beat pulse
TEMPO_REF_BPM = 120.0
METERS = (3, 4)

# columns of a track
BEAT, BAR, ONSET = 0, 1, 2
MFCC = slice(3, 3 + N_MFCC)
CHROMA = slice(3 + N_MFCC, 3 + N_MFCC + N_CHROMA)
TRACK_DIM = 3 + N_MFCC + N_CHROMA
# channels the model reads
FEATURE_NAMES = (("beat_sin", "beat_cos", "bar_sin", "bar_cos", "tempo", "beat_pulse", "onset")
                 + tuple(f"mfcc{i}" for i in range(N_MFCC))
                 + ("C", "C#", "D", "D#", "E", "F", "F#", "G", "G#", "A", "A#", "B"))
RHYTHM_DIM = len(FEATURE_NAMES)


class RhythmError(ValueError):
    """Rhythm features asked of inputs that cannot give them."""


# --- beats as a coordinate --------------------------------------------------------------------------------
def beat_coordinate(times, beats) -> np.ndarray:
    """The fractional beat count at each time: ``k`` at the k-th beat, linear between beats, extended before
    the first and after the last beat at the neighbouring interval's rate. NaN everywhere with fewer than
    two beats."""
    t = np.asarray(times, dtype=np.float64)
    b = np.unique(np.asarray(beats, dtype=np.float64))
    b = b[np.isfinite(b)]
    if b.size < 2:
        return np.full(t.shape, np.nan)
    k = np.arange(b.size, dtype=np.float64)
    out = np.interp(t, b, k)
    lo, hi = t < b[0], t > b[-1]
    out[lo] = (t[lo] - b[0]) / (b[1] - b[0])
    out[hi] = k[-1] + (t[hi] - b[-1]) / (b[-1] - b[-2])
    return out


def _flux(db: np.ndarray) -> np.ndarray:
    """Spectral flux of a dB spectrogram ``(T, bands)``: the mean positive difference to the previous frame
    (librosa's onset_strength with lag 1), 0 at the first frame. The floor is clipped 80 dB below the peak
    (librosa's top_db), so digital silence next to a faint sound is not an onset."""
    if db.shape[0] < 2:
        return np.zeros(db.shape[0])
    db = np.maximum(db, db.max() - 80.0)
    return np.concatenate([[0.0], np.maximum(0.0, np.diff(db, axis=0)).mean(axis=1)])


def bass_bands(n_mels: int = N_MELS, fmax_hz: float = BASS_HZ) -> int:
    """How many of the model's mel bands lie below ``fmax_hz`` (at least 2)."""
    from .spectral import _hz_to_mel, _mel_to_hz
    edges = _mel_to_hz(np.linspace(_hz_to_mel(0.0), _hz_to_mel(SR / 2.0), n_mels + 2))
    return max(2, int(np.sum(edges[1:-1] < fmax_hz)))


def estimate_bars(beats, bass_onset: np.ndarray, rate: float, meters=METERS) -> tuple[int, int]:
    """(beats per bar, index of the first downbeat) from the bass onsets at the beats: for 3 and 4 beats a
    bar, the phase whose beats carry the most bass onset, and of the two meters the one whose best phase
    stands out most (in standard deviations of the per-beat strength). 4/4 from phase 0 with too few beats."""
    b = np.asarray(beats, dtype=np.float64)
    if b.size < 8:
        return (4 if 4 in meters else meters[0]), 0
    idx = np.clip(np.round(b * rate).astype(np.int64), 0, max(bass_onset.shape[0] - 1, 0))
    s = np.maximum.reduce([bass_onset[np.clip(idx + d, 0, bass_onset.shape[0] - 1)] for d in (-1, 0, 1)])
    spread = float(s.std()) or 1.0
    best = (-np.inf, 4, 0)
    for m in meters:
        per_phase = np.array([s[k::m].mean() for k in range(m)])
        k = int(np.argmax(per_phase))
        score = (per_phase[k] - np.delete(per_phase, k).mean()) / spread * np.sqrt(b.size / m)
        if score > best[0]:
            best = (score, m, k)
    return best[1], best[2]


def _chroma_basis(sr: int, n_fft: int) -> np.ndarray:
    """``(12, 1 + n_fft // 2)``: each FFT bin from 55 Hz to 5 kHz on its pitch class (C = 0), with a raised-
    cosine weight over +-1 semitone so a tone between bins splits between its neighbours."""
    freqs = np.fft.rfftfreq(n_fft, 1.0 / sr)
    basis = np.zeros((N_CHROMA, freqs.size))
    ok = (freqs >= 55.0) & (freqs <= 5000.0)
    midi = 69.0 + 12.0 * np.log2(freqs[ok] / 440.0)
    cols = np.nonzero(ok)[0]
    for pc in range(N_CHROMA):
        d = (midi - pc + 6.0) % 12.0 - 6.0            # semitones to the nearest pitch of class pc
        basis[pc, cols] = np.where(np.abs(d) < 1.0, 0.5 + 0.5 * np.cos(np.pi * d), 0.0)
    return basis


def chroma(samples, sr: int = SR, n_fft: int = N_FFT, hop: int = HOP, chunk: int = 2048) -> np.ndarray:
    """``(1 + len // hop, 12)`` chroma of centred frames (frame i at ``i * hop / sr``), each frame divided by its
    largest class (librosa's chroma_stft norm); silent frames are zero. STFT in chunks: bounded memory."""
    from .spectral import stft_power

    y = np.asarray(samples, dtype=np.float32)
    n_frames = 1 + len(y) // hop
    padded = np.pad(y, (n_fft // 2, n_fft // 2))
    basis = _chroma_basis(sr, n_fft).astype(np.float32)
    out = np.empty((n_frames, N_CHROMA), dtype=np.float32)
    for f0 in range(0, n_frames, chunk):
        f1 = min(n_frames, f0 + chunk)
        out[f0:f1] = (basis @ stft_power(padded[f0 * hop: (f1 - 1) * hop + n_fft], n_fft, hop)).T
    top = out.max(axis=1, keepdims=True)
    return np.where(top > 1e-8, out / np.maximum(top, 1e-8), 0.0).astype(np.float32)


def _standardise(x: np.ndarray) -> np.ndarray:
    mean = x.mean(axis=0, keepdims=True)
    std = x.std(axis=0, keepdims=True)
    return (x - mean) / np.maximum(std, 1e-3)


def rhythm_track(samples, sr: int, beats, mel: np.ndarray | None = None, fps: float = TRACK_FPS,
                 meter: int | None = None, chroma_frames: np.ndarray | None = None) -> np.ndarray:
    """A song's rhythm track ``(T, TRACK_DIM)`` float32 at ``fps`` on song time (row k at ``k / fps``,
    ``T = floor(duration * fps) + 1``); see the module docstring. ``samples`` mono at ``sr`` (16 kHz, the
    model's rate; others are resampled by :func:`log_mel`); ``beats`` in seconds; ``mel`` the song's
    :func:`log_mel` when the caller has it already, ``chroma_frames`` its :func:`chroma` likewise; ``meter`` the
    beats per bar when known (a waltz: 3), else estimated from the bass."""
    y = np.asarray(samples, dtype=np.float32)
    if y.ndim != 1:
        raise RhythmError(f"rhythm features need mono samples (1-D), got shape {y.shape}")
    if sr != SR:
        import librosa
        y = librosa.resample(y, orig_sr=sr, target_sr=SR, res_type="soxr_hq").astype(np.float32)
    if mel is None:
        mel = log_mel(y, SR)
    track = track_from_mel(mel, beats, len(y) / SR, fps, meter)
    ch = (chroma(y, SR) if chroma_frames is None else chroma_frames).astype(np.float64)
    t = np.arange(track.shape[0]) / fps
    t_ch = np.arange(ch.shape[0]) * HOP / SR
    for c in range(N_CHROMA):
        track[:, CHROMA.start + c] = np.interp(t, t_ch, ch[:, c])
    return track


def track_from_mel(mel: np.ndarray, beats, duration: float, fps: float = TRACK_FPS,
                   meter: int | None = None) -> np.ndarray:
    """The rhythm track from a log-Mel and beats alone: every column but the chroma (zero), which needs the
    audio (:func:`rhythm_track`)."""
    mel = np.asarray(mel, dtype=np.float64)
    if mel.ndim != 2 or mel.shape[1] != N_MELS or mel.shape[0] < 1:
        raise RhythmError(f"expected a (T, {N_MELS}) log-Mel, got shape {mel.shape}")
    if not (np.isfinite(duration) and duration >= 0 and fps > 0):
        raise RhythmError(f"bad rhythm track: duration {duration} s at {fps} fps")
    n = int(np.floor(duration * fps + 1e-9)) + 1
    t = np.arange(n) / fps
    t_mel = np.arange(mel.shape[0]) / AUDIO_FPS
    spectral = _standardise(np.concatenate([_flux(mel)[:, None], _scipy_dct(mel)[:, :N_MFCC]], axis=1))
    beats = np.asarray(beats, dtype=np.float64).reshape(-1)
    out = np.zeros((n, TRACK_DIM), dtype=np.float64)
    out[:, BEAT] = beat_coordinate(t, beats)
    meter, phase = estimate_bars(beats, _flux(mel[:, :bass_bands()]), AUDIO_FPS,
                                 (meter,) if meter else METERS)   # a known meter: only its downbeat phase
    out[:, BAR] = (out[:, BEAT] - phase) / meter
    for c in range(spectral.shape[1]):
        out[:, ONSET + c] = np.interp(t, t_mel, spectral[:, c])
    return out.astype(np.float32)


def _scipy_dct(x: np.ndarray) -> np.ndarray:
    from scipy.fft import dct
    return dct(x, type=2, norm="ortho", axis=1)


def resample_track(track: np.ndarray, frames) -> np.ndarray:
    """Rows of ``track`` at fractional row indices ``frames`` (linear between rows; the beat and bar
    coordinates extended past the ends at the edge rows' slope, the other columns held), float32."""
    return _rows(np.asarray(track), frames).astype(np.float32)


def _rows(track: np.ndarray, frames: np.ndarray) -> np.ndarray:
    n = track.shape[0]
    f = np.asarray(frames, dtype=np.float64)
    i0 = np.clip(np.floor(f).astype(np.int64), 0, max(n - 2, 0))
    i1 = np.minimum(i0 + 1, n - 1)
    w = (f - i0)[:, None]
    rows = track[i0].astype(np.float64) * (1 - w) + track[i1].astype(np.float64) * w
    held = np.clip(f, 0, n - 1)
    j0 = np.clip(np.floor(held).astype(np.int64), 0, n - 1)
    j1 = np.minimum(j0 + 1, n - 1)
    wh = (held - j0)[:, None]
    rows[:, ONSET:] = track[j0, ONSET:] * (1 - wh) + track[j1, ONSET:] * wh
    return rows


def rhythm_window(track: np.ndarray, start_s: float, n_frames: int, fps: float = 30.0, rate: float = 1.0,
                  track_fps: float = TRACK_FPS) -> np.ndarray:
    """The model's rhythm channels ``(n_frames, RHYTHM_DIM)`` float32 for motion frames at ``fps`` from song time
    ``start_s``, the song played ``rate`` times as fast (motion frame k hears song time
    ``start_s + k * rate / fps``)."""
    if not (np.isfinite(start_s) and n_frames >= 0 and fps > 0 and rate > 0):
        raise RhythmError(f"bad rhythm window: start {start_s}, frames {n_frames}, fps {fps}, rate {rate}")
    return rhythm_at(track, start_s + np.arange(int(n_frames), dtype=np.float64) * rate / fps, rate, track_fps)


def rhythm_at(track: np.ndarray, song_times, rate: float = 1.0, track_fps: float = TRACK_FPS) -> np.ndarray:
    """The model's rhythm channels ``(len(song_times), RHYTHM_DIM)`` at the given song times, the song heard
    ``rate`` times as fast (the tempo channel and the pulse width are in heard time)."""
    track = np.asarray(track)
    if track.ndim != 2 or track.shape[1] != TRACK_DIM or track.shape[0] < 1:
        raise RhythmError(f"a rhythm track is (T, {TRACK_DIM}), got shape {track.shape}")
    song_t = np.asarray(song_times, dtype=np.float64).reshape(-1)
    rows = _rows(track, song_t * track_fps)
    out = np.zeros((song_t.size, RHYTHM_DIM), dtype=np.float64)
    beat, bar = rows[:, BEAT], rows[:, BAR]
    if np.isfinite(beat).all() and track.shape[0] >= 2:
        # beats per second of the music as heard: the coordinate's slope over one track row, times the rate
        ahead = _rows(track, song_t * track_fps + 0.5)[:, BEAT]
        behind = _rows(track, song_t * track_fps - 0.5)[:, BEAT]
        bps = np.maximum((ahead - behind) * track_fps * rate, 1e-3)
        out[:, 0], out[:, 1] = np.sin(2 * np.pi * beat), np.cos(2 * np.pi * beat)
        out[:, 2], out[:, 3] = np.sin(2 * np.pi * bar), np.cos(2 * np.pi * bar)
        out[:, 4] = np.clip(np.log2(bps * 60.0 / TEMPO_REF_BPM), -2.0, 2.0)
        dist_s = np.abs(beat - np.round(beat)) / bps
        out[:, 5] = np.exp(-0.5 * (dist_s / PULSE_S) ** 2)
    out[:, 6:6 + 1 + N_MFCC] = rows[:, ONSET:ONSET + 1 + N_MFCC]
    out[:, 6 + 1 + N_MFCC:] = rows[:, CHROMA]
    return out.astype(np.float32)
