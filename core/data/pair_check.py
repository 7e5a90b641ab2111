"""Pair check: is a dance's motion aligned with its song in a way a model can learn?

For one clip (positions at ``fps``) and the song time of its frame 0 (``offset_s``) this module measures:

- **kinematic beats**: strict minima of the mean joint speed after a Gaussian of ``KIN_SIGMA`` = 2 frames
  (``core.data.kinematic_beats``; the data README's measurement);
- **music beats**: the app's own (``core.features.beats.beat_times``, the beats the tempo lock and the training
  pairs use): without a style ("default") and at the dance's style's level ("tuned",
  ``core.features.style_tempo.STYLE_TEMPO``);
- **BAS** in both published definitions (``core.metrics.beat_alignment``) against the true beats and against
  the same beats shifted by a random fraction of their interval (the null: same tempo, random phase);
- **phase locking**: the mean resultant length R of the minima's phase within the beat interval, the best
  phase, and Rayleigh's p-value, over the whole dance, its thirds (drift) and the half-beat and bar grids;
- **lag search**: the lag within +-2 s (on the 62.5 Hz onset-envelope grid, finer than the 31.25 Hz mel
  grid) that maximises the Pearson correlation of the song's onset envelope with a train of the motion's
  kinematic beats, and a null from the same motion cut into blocks and shuffled (which keeps the step rate
  and destroys any phase relation that holds over the dance).

Everything is in seconds of clip time unless a name says ``song``: clip time t is song time ``offset_s + t``.
"""
from __future__ import annotations

import math
from itertools import pairwise

import numpy as np
from scipy.ndimage import gaussian_filter1d

from core.data.kinematic_beats import kinematic_beat_frames, mean_joint_speed
from core.features.beats import BEAT_HOP, beat_times, onset_envelope
from core.features.style_tempo import STYLE_TEMPO
from core.metrics.beat_alignment import bas_bailando, bas_fact

KIN_SIGMA = 2.0            # frames: the smoothing of the speed before its minima are taken (data README)
MAX_LAG_S = 2.0
N_SHIFT_DRAWS = 32
TRAIN_SIGMA_S = 0.05       # width of each kinematic beat in the beat train the lag search correlates
SHUFFLE_BLOCK_S = 2.0


class PairCheckError(ValueError):
    """A clip or song the pair check cannot be computed from."""


# ------------------------------------------------------------------------------------------ motion side


def smoothed_speed(positions, fps: float, sigma: float = KIN_SIGMA) -> np.ndarray:
    """Mean joint speed (m/s) per frame, Gaussian-smoothed with ``sigma`` frames."""
    return gaussian_filter1d(mean_joint_speed(positions, fps), float(sigma), mode="nearest")


def speed_minima(positions, fps: float, sigma: float = KIN_SIGMA) -> np.ndarray:
    """Kinematic beat times (s): strict minima of the speed smoothed with ``sigma`` frames."""
    return kinematic_beat_frames(positions, fps, smooth_sigma=sigma, order=1) / float(fps)


# ------------------------------------------------------------------------------------------- music side


def track_beats(samples, sr: int, style: str | None = None) -> np.ndarray:
    """Beat times (s) the app finds in the song (:func:`core.features.beats.beat_times`): without a style, or at
    the level of ``style`` (a key of :data:`STYLE_TEMPO`); empty for silence."""
    if style is not None and style not in STYLE_TEMPO:
        raise PairCheckError(f"no strict tempo is known for the style {style!r}; known: {sorted(STYLE_TEMPO)}")
    return beat_times(np.asarray(samples, dtype=np.float32), sr, style=style)


def low_band_onsets(samples, sr: int, hop: int = BEAT_HOP, fmax: float = 200.0) -> np.ndarray:
    """Onset strength of the bass (mel bands below ``fmax`` Hz), index i at time ``i * hop / sr``."""
    import librosa

    y = np.asarray(samples, dtype=np.float32)
    # 4096-sample windows: 3.9 Hz bins at 16 kHz, so that each of the 12 bass bands gets FFT bins
    mel = librosa.feature.melspectrogram(y=y, sr=sr, n_fft=4096, hop_length=hop, n_mels=12, fmin=20.0, fmax=fmax)
    return librosa.onset.onset_strength(S=librosa.power_to_db(mel), sr=sr, hop_length=hop).astype(np.float64)


def envelope_at(env: np.ndarray, rate: float, times) -> np.ndarray:
    """The envelope's maximum within +-1 frame of each time (0 outside it)."""
    t = np.asarray(times, dtype=np.float64)
    idx = np.round(t * rate).astype(np.int64)
    out = np.zeros(t.shape)
    for d in (-1, 0, 1):
        j = idx + d
        ok = (j >= 0) & (j < env.shape[0])
        out[ok] = np.maximum(out[ok], env[j[ok]])
    return out


def downbeats(beats, beats_per_bar: int, strength: np.ndarray, rate: float) -> tuple[np.ndarray, int, np.ndarray]:
    """(bar start times, chosen phase, mean strength per phase): every ``beats_per_bar``-th beat, starting at
    the phase whose beats carry the strongest ``strength`` (an onset envelope sampled at ``rate`` Hz)."""
    b = np.asarray(beats, dtype=np.float64)
    m = int(beats_per_bar)
    if m < 1 or b.size < m:
        raise PairCheckError(f"need at least {m} beats for bars of {m}, got {b.size}")
    s = envelope_at(strength, rate, b)
    per_phase = np.array([s[k::m].mean() for k in range(m)])
    k = int(np.argmax(per_phase))
    return b[k::m], k, per_phase


def half_beats(beats) -> np.ndarray:
    """The beats and the midpoints between them."""
    b = np.asarray(beats, dtype=np.float64)
    if b.size < 2:
        return b.copy()
    return np.sort(np.concatenate([b, 0.5 * (b[1:] + b[:-1])]))


# ------------------------------------------------------------------------------------------ phase locking


def beat_phases(times, beats) -> np.ndarray:
    """Phase in [0, 1) of each time within its beat interval; times outside the first..last beat are dropped."""
    t = np.asarray(times, dtype=np.float64)
    b = np.asarray(beats, dtype=np.float64)
    if b.size < 2:
        return np.zeros(0)
    t = t[(t >= b[0]) & (t < b[-1])]
    k = np.searchsorted(b, t, side="right") - 1
    return (t - b[k]) / (b[k + 1] - b[k])


def rayleigh_p(r: float, n: int) -> float:
    """Rayleigh test p-value for mean resultant length ``r`` of ``n`` phases (Zar's approximation)."""
    if n < 2:
        return 1.0
    rn = r * n
    z = rn * rn / n
    p = math.exp(math.sqrt(1.0 + 4.0 * n + 4.0 * (n * n - rn * rn)) - (1.0 + 2.0 * n))
    return float(min(1.0, max(p, 0.0))) if z > 0 else 1.0


def phase_locking(phases) -> dict:
    """Mean resultant length R, best phase (fraction of the interval, in [0, 1)), n and Rayleigh's p."""
    ph = np.asarray(phases, dtype=np.float64)
    n = int(ph.size)
    if n == 0:
        return {"R": float("nan"), "phase": float("nan"), "n": 0, "p": 1.0}
    z = np.exp(2j * np.pi * ph).mean()
    r = float(abs(z))
    return {"R": r, "phase": float((np.angle(z) / (2 * np.pi)) % 1.0), "n": n, "p": rayleigh_p(r, n)}


def locking_in_parts(times, beats, parts: int = 3) -> list[dict]:
    """:func:`phase_locking` of the minima in ``parts`` equal stretches of the beat span (drift)."""
    b = np.asarray(beats, dtype=np.float64)
    t = np.asarray(times, dtype=np.float64)
    if b.size < 2:
        return [phase_locking([]) for _ in range(parts)]
    edges = np.linspace(b[0], b[-1], parts + 1)
    return [phase_locking(beat_phases(t[(t >= lo) & (t < hi)], b)) for lo, hi in pairwise(edges)]


def circular_spread(phases_a) -> float:
    """Largest circular distance (fraction of a cycle, 0-0.5) between consecutive phases of a list."""
    ph = np.asarray(phases_a, dtype=np.float64)
    ph = ph[np.isfinite(ph)]
    if ph.size < 2:
        return float("nan")
    d = np.abs((np.diff(ph) + 0.5) % 1.0 - 0.5)
    return float(d.max())


# --------------------------------------------------------------------------------------------------- BAS


def shifted_beats(beats, fraction: float) -> np.ndarray:
    """Each beat moved by ``fraction`` of its interval to the next beat (the last one by the last interval)."""
    b = np.asarray(beats, dtype=np.float64)
    if b.size < 2:
        return b.copy()
    iv = np.diff(b)
    iv = np.concatenate([iv, iv[-1:]])
    return b + float(fraction) * iv


def bas_against(positions, fps: float, beats_clip, n_draws: int = N_SHIFT_DRAWS, seed: int = 0) -> dict:
    """BAS (FACT and Bailando) against ``beats_clip`` and against ``n_draws`` randomly shifted copies.

    Per definition: ``true``, ``shifted`` (mean over the draws), ``sd`` (their std), ``diff`` = true - shifted
    ``z`` = diff / sd (how far the true beats stand out of the same-tempo, random-phase null, in its standard
    deviations) and ``p`` the null's share above the true score (plus one, over draws plus one). Even a
    motion stopping exactly on every beat reaches only z ~ 1.2 (shifts near 0 or 1 score as high): read ``p``.
    """
    b = np.asarray(beats_clip, dtype=np.float64)
    fracs = np.random.default_rng(seed).uniform(0.0, 1.0, int(n_draws))
    out = {}
    for name, fn in (("fact", bas_fact), ("bailando", bas_bailando)):
        true = fn(positions, b, fps)
        null = np.array([fn(positions, shifted_beats(b, f), fps) for f in fracs])
        sd = float(null.std(ddof=1)) if null.size > 1 else float("nan")
        diff = float(true - null.mean())
        out[name] = {"true": float(true), "shifted": float(null.mean()), "sd": sd, "diff": diff,
                     "z": diff / sd if sd > 0 else float("nan"),
                     # strictly above: a copy shifted by less than half a frame equals the true beats
                     "p": float((1 + np.sum(null > true + 1e-12)) / (1 + null.size))}
    return out


# ---------------------------------------------------------------------------------------------- lag search


def beat_train(times, n: int, rate: float, sigma_s: float = TRAIN_SIGMA_S) -> np.ndarray:
    """A sum of Gaussians of ``sigma_s`` at ``times`` (s), sampled at ``rate`` Hz on ``n`` samples."""
    grid = np.arange(n) / float(rate)
    out = np.zeros(n)
    for t in np.asarray(times, dtype=np.float64):
        lo, hi = np.searchsorted(grid, [t - 4 * sigma_s, t + 4 * sigma_s])
        out[lo:hi] += np.exp(-0.5 * ((grid[lo:hi] - t) / sigma_s) ** 2)
    return out


def lag_correlation(env: np.ndarray, rate: float, offset_s: float, motion: np.ndarray,
                    max_lag_s: float = MAX_LAG_S) -> tuple[np.ndarray, np.ndarray]:
    """(lags in s, Pearson correlation) of ``env[song time offset + lag + t]`` with ``motion[t]``.

    ``env`` is the song's onset envelope and ``motion`` a motion signal, both at ``rate`` Hz; a positive lag
    means the motion's frame 0 belongs at song time ``offset_s + lag``. Lags whose window leaves the song get
    NaN.
    """
    env = np.asarray(env, dtype=np.float64)
    m = np.asarray(motion, dtype=np.float64)
    m = (m - m.mean()) / (m.std() + 1e-12)
    k_max = int(round(max_lag_s * rate))
    start0 = int(round(offset_s * rate))
    lags = np.arange(-k_max, k_max + 1)
    corr = np.full(lags.shape, np.nan)
    for i, k in enumerate(lags):
        s = start0 + k
        if s < 0 or s + m.size > env.size:
            continue
        w = env[s: s + m.size]
        sd = w.std()
        if sd > 0:
            corr[i] = float(np.dot((w - w.mean()) / sd, m) / m.size)
    return lags / float(rate), corr


def block_shuffle_times(times, duration: float, block_s: float, rng) -> np.ndarray:
    """The times cut into blocks of ``block_s`` and the blocks put back in a random order."""
    t = np.asarray(times, dtype=np.float64)
    n_blocks = max(1, int(math.ceil(duration / block_s)))
    order = rng.permutation(n_blocks)
    out = []
    for new_pos, old in enumerate(order):
        sel = t[(t >= old * block_s) & (t < (old + 1) * block_s)]
        out.append(sel - old * block_s + new_pos * block_s)
    return np.sort(np.concatenate(out)) if out else t


def best_lag(env: np.ndarray, rate: float, offset_s: float, minima, duration_s: float,
             max_lag_s: float = MAX_LAG_S, n_null: int = 50, seed: int = 0) -> dict:
    """The lag maximising the onset-envelope / kinematic-beat-train correlation, with a block-shuffle null.

    ``p`` is the fraction of block-shuffled motions (``SHUFFLE_BLOCK_S`` blocks) whose best correlation within
    +-``max_lag_s`` reaches the real one (plus one, over ``n_null`` plus one).
    """
    n = int(round(duration_s * rate))
    if n < 2:
        raise PairCheckError(f"the motion is too short ({duration_s:.2f} s) for a lag search")
    lags, corr = lag_correlation(env, rate, offset_s, beat_train(minima, n, rate), max_lag_s)
    if not np.isfinite(corr).any():
        raise PairCheckError(f"no lag within +-{max_lag_s} s keeps the motion inside the song")
    i = int(np.nanargmax(corr))
    rng = np.random.default_rng(seed)
    null = []
    for _ in range(int(n_null)):
        shuffled = block_shuffle_times(minima, duration_s, SHUFFLE_BLOCK_S, rng)
        _, c = lag_correlation(env, rate, offset_s, beat_train(shuffled, n, rate), max_lag_s)
        null.append(np.nanmax(c))
    null = np.asarray(null)
    peak = float(corr[i])
    return {"lag_s": float(lags[i]), "corr": peak, "corr_at_zero": float(corr[lags.size // 2]),
            "null_mean": float(null.mean()) if null.size else float("nan"),
            "null_sd": float(null.std(ddof=1)) if null.size > 1 else float("nan"),
            "p": float((1 + np.sum(null >= peak)) / (1 + null.size)), "lags": lags, "corr_curve": corr}


# ------------------------------------------------------------------------------------------- time scale


SCALES = np.round(np.arange(0.97, 1.03 + 1e-9, 0.0005), 4)


def dominant_frequency(signal, rate: float, f_lo: float = 0.2, f_hi: float = 3.0, step: float = 0.0005) -> float:
    """The frequency (Hz) of the largest periodogram peak of ``signal`` (mean removed) between the bounds,
    on a grid of ``step`` Hz (a zero-padded FFT)."""
    x = np.asarray(signal, dtype=np.float64)
    x = x - x.mean()
    n_fft = max(x.size, int(math.ceil(rate / step)))
    power = np.abs(np.fft.rfft(x, n_fft)) ** 2
    fr = np.fft.rfftfreq(n_fft, 1.0 / rate)
    sel = (fr >= f_lo) & (fr <= f_hi)
    if not sel.any():
        raise PairCheckError(f"no frequency between {f_lo} and {f_hi} Hz at a rate of {rate} Hz")
    return float(fr[sel][int(np.argmax(power[sel]))])


def beat_period(beats) -> float:
    """The beat period (s): slope of a straight line through the beat times (robust to one missed beat less
    than the median interval is to a drifting tempo)."""
    b = np.asarray(beats, dtype=np.float64)
    if b.size < 3:
        raise PairCheckError(f"need at least 3 beats for a beat period, got {b.size}")
    return float(np.polyfit(np.arange(b.size), b, 1)[0])


def motion_grid_beats(f_motion: float, period: float, max_q: int = 8) -> tuple[int, float]:
    """(q, ratio): the motion's dominant period is nearest to ``q`` beats (1..max_q); ``ratio`` is the motion's
    frequency over the music's at that multiple (1.0 = the dancer repeats exactly every q beats)."""
    f_beat = 1.0 / period
    qs = np.arange(1, max_q + 1)
    k = int(np.argmin(np.abs(np.log(f_motion * qs / f_beat))))
    q = int(qs[k])
    return q, float(f_motion * q / f_beat)


def scale_scan(minima, beats_song, offset_s: float, every: int, scales=SCALES) -> np.ndarray:
    """Rayleigh Z = n R^2 of the minima's phase within every ``every``-th beat, for motion time mapped to song
    time as ``offset_s + scale * t``; one value per scale. A lag only rotates the phases, so Z does not depend
    on it: the scale is found without the offset."""
    b = np.asarray(beats_song, dtype=np.float64)[:: int(every)]
    out = np.zeros(len(scales))
    for i, sc in enumerate(scales):
        lock = phase_locking(beat_phases(offset_s + sc * np.asarray(minima, dtype=np.float64), b))
        out[i] = lock["n"] * lock["R"] ** 2 if lock["n"] else 0.0
    return out


# ------------------------------------------------------------------------------------------------ one pair


def _beats_in_clip(beats_song, offset_s: float, duration_s: float) -> np.ndarray:
    b = np.asarray(beats_song, dtype=np.float64) - offset_s
    return b[(b >= 0) & (b <= duration_s)]


def alignment_summary(positions, fps: float, minima, beats_clip, n_draws: int = N_SHIFT_DRAWS,
                      seed: int = 0) -> dict:
    """BAS margins, phase locking (whole, thirds), half-beat locking and rates for one beat list."""
    b = np.asarray(beats_clip, dtype=np.float64)
    if b.size < 4:
        raise PairCheckError(f"only {b.size} beats fall inside the motion: too few to check the alignment")
    duration = positions.shape[0] / float(fps)
    ph = beat_phases(minima, b)
    whole = phase_locking(ph)
    thirds = locking_in_parts(minima, b, 3)
    half = phase_locking((2.0 * ph) % 1.0)
    period = float(np.median(np.diff(b)))
    return {
        "n_beats": int(b.size), "tempo_bpm": 60.0 / period, "beat_period_s": period,
        "bas": bas_against(positions, fps, b, n_draws, seed),
        "locking": whole, "locking_thirds": thirds,
        "thirds_phase_spread": circular_spread([d["phase"] for d in thirds]),
        "locking_half_beat": half,
        # the rate of minima times the tracked beat period: minima per beat over the whole dance
        "minima_per_beat": len(minima) / duration * period,
        "best_phase_s": whole["phase"] * period,
    }


def _bar_block(p, fps, minima, bars_clip, n_draws, seed) -> dict:
    return {"locking": phase_locking(beat_phases(minima, bars_clip)),
            "bas": bas_against(p, fps, bars_clip, n_draws, seed) if bars_clip.size >= 2 else None}


def check_pair(positions, fps: float, samples, sr: int, offset_s: float, style: str | None,
               n_draws: int = N_SHIFT_DRAWS, n_null: int = 50, seed: int = 0) -> dict:
    """The whole check for one dance: ``positions`` (N, J, 3) at ``fps``, the whole song (mono ``samples`` at
    ``sr``), the song time of frame 0 and the dance's style (for the tuned tracker and the bar length).

    Returns a JSON-ready dict, plus ``"_arrays"`` (song-time beats of both trackers, the bars and the minima)
    for :func:`rescaled_check`; drop it before writing.
    """
    p = np.asarray(positions, dtype=np.float64)
    if p.ndim != 3 or p.shape[0] < 10:
        raise PairCheckError(f"need a motion of at least 10 frames (N, J, 3), got shape {p.shape}")
    if style not in STYLE_TEMPO:
        raise PairCheckError(f"no strict tempo is known for the style {style!r}; known: {sorted(STYLE_TEMPO)}")
    duration = p.shape[0] / float(fps)
    song_len = len(samples) / float(sr)
    if offset_s < 0 or offset_s >= song_len:
        raise PairCheckError(f"the offset {offset_s:.2f} s lies outside the song ({song_len:.2f} s)")
    minima = speed_minima(p, fps)
    rate = sr / float(BEAT_HOP)
    _, env = onset_envelope(samples, sr, BEAT_HOP)
    env = env.astype(np.float64)

    default_song = track_beats(samples, sr)
    default = _beats_in_clip(default_song, offset_s, duration)
    out = {"duration_s": duration, "song_s": song_len, "offset_s_given": float(offset_s), "style": style,
           "n_minima": int(minima.size), "minima_per_s": minima.size / duration,
           "default": alignment_summary(p, fps, minima, default, n_draws, seed)}
    out["minima_per_beat"] = out["default"]["minima_per_beat"]

    # (a) the beats at the style's level
    tuned_song = track_beats(samples, sr, style)
    tuned = _beats_in_clip(tuned_song, offset_s, duration)
    out["tuned"] = alignment_summary(p, fps, minima, tuned, n_draws, seed)
    out["tuned"]["minima_per_beat"] = minima.size / duration * out["tuned"]["beat_period_s"]

    # (b) bars (downbeat phase from the bass onsets) and half-beats, on the tuned beats
    m = STYLE_TEMPO[style].beats_per_bar
    bars_song, k, per_phase = downbeats(tuned_song, m, low_band_onsets(samples, sr), rate)
    bars = _beats_in_clip(bars_song, offset_s, duration)
    out["bars"] = {"beats_per_bar": m, "downbeat_phase": k, "phase_strength": per_phase.tolist(),
                   **_bar_block(p, fps, minima, bars, n_draws, seed)}
    out["bars"]["best_phase_s"] = out["bars"]["locking"]["phase"] * m * out["tuned"]["beat_period_s"]
    out["half_beats"] = {"bas": bas_against(p, fps, half_beats(tuned), n_draws, seed)}

    # (c) the lag that best aligns the onset envelope with the kinematic beats
    lag = best_lag(env, rate, offset_s, minima, duration, n_null=n_null, seed=seed)
    out["lag"] = {k: v for k, v in lag.items() if k not in ("lags", "corr_curve")}
    out["lag"]["lag_over_period"] = lag["lag_s"] / out["tuned"]["beat_period_s"]
    corrected = _beats_in_clip(tuned_song, offset_s + lag["lag_s"], duration)
    out["corrected"] = alignment_summary(p, fps, minima, corrected, n_draws, seed) if corrected.size >= 4 else None

    # (d) the time base: the motion's own period against the music's, and the scale that locks them best
    period = beat_period(tuned)
    f_motion = dominant_frequency(smoothed_speed(p, fps), fps)
    q, ratio = motion_grid_beats(f_motion, period)
    z = scale_scan(minima, tuned_song, offset_s, q)
    zb = scale_scan(minima, tuned_song, offset_s, m)
    one = int(np.argmin(np.abs(SCALES - 1.0)))
    out["tempo"] = {"beat_period_s": period, "motion_freq_hz": f_motion, "motion_period_beats": q,
                    "motion_over_music": ratio,
                    "grid_z_at_1": float(z[one]), "grid_best_scale": float(SCALES[int(np.argmax(z))]),
                    "grid_best_z": float(z.max()), "bar_z_at_1": float(zb[one]),
                    "bar_best_scale": float(SCALES[int(np.argmax(zb))]), "bar_best_z": float(zb.max())}
    out["_arrays"] = {"tuned_song": tuned_song, "bars_song": bars_song, "minima": minima,
                      "grid_z": z, "bar_z": zb}
    return out


def rescaled_check(positions, fps: float, offset_s: float, beats_song, bars_song, scale: float, lag_s: float = 0.0,
                   n_draws: int = N_SHIFT_DRAWS, seed: int = 0) -> dict:
    """Beats, bars and BAS with motion time t mapped to song time ``offset_s + lag_s + scale * t``.

    The beats are mapped into motion time instead, ``(b - offset_s - lag_s) / scale``, which is the same
    comparison without resampling the motion.
    """
    p = np.asarray(positions, dtype=np.float64)
    duration = p.shape[0] / float(fps)
    minima = speed_minima(p, fps)
    to_motion = lambda b: (np.asarray(b, dtype=np.float64) - offset_s - lag_s) / float(scale)  # noqa: E731
    beats = to_motion(beats_song)
    beats = beats[(beats >= 0) & (beats <= duration)]
    bars = to_motion(bars_song)
    bars = bars[(bars >= 0) & (bars <= duration)]
    return {"scale": float(scale), "lag_s": float(lag_s),
            "beats": alignment_summary(p, fps, minima, beats, n_draws, seed),
            "bars": _bar_block(p, fps, minima, bars, n_draws, seed)}
