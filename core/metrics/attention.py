"""Does the cross-attention look at the beats? (MoFusion Fig. 4: the music cross-attention peaks on beats.)

The paper shows the attention maps; these functions turn them into numbers. Audio frame ``k`` of the log-Mel
context sits at ``k / audio_fps`` seconds (``audio_fps = 16000 / 512 = 31.25``, librosa's centred frames).

- :func:`attention_beat_mass`: the fraction of the attention mass on audio frames within ``±window_s`` of a
  music beat, next to the fraction uniform attention would put there (the share of audio frames near a beat).
  Their ratio is > 1 when the attention concentrates on beats, 1 when it ignores them.
- :func:`attention_on_beat_curve`: the mean attention weight as a function of the signed offset (in audio
  frames, reported in seconds) of an audio frame from its nearest beat: a peak at 0 is a beat-locked map.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.features.audio import AUDIO_FPS
from core.metrics.checks import MetricError, positive


def _attention(attn) -> np.ndarray:
    """``(..., Nq, La)`` non-negative weights -> ``(Q, La)`` with every leading axis folded into rows."""
    a = np.asarray(attn, dtype=np.float64)
    if a.ndim < 1 or a.shape[-1] == 0:
        raise MetricError(f"attention must have the audio frames on its last axis, got shape {a.shape}")
    if not np.isfinite(a).all() or (a < 0).any():
        raise MetricError("attention weights must be finite and non-negative")
    return a.reshape(-1, a.shape[-1])


def _beats(music_beats_s) -> np.ndarray:
    b = np.asarray(music_beats_s, dtype=np.float64).reshape(-1)
    if b.size == 0:
        raise MetricError("no music beats given")
    if not np.isfinite(b).all():
        raise MetricError("music beat times contain NaN or infinite values")
    return np.sort(b)


def _offset_to_nearest(times: np.ndarray, beats: np.ndarray) -> np.ndarray:
    """Signed ``time - nearest beat`` (s) for each time."""
    d = times[:, None] - beats[None, :]
    return d[np.arange(times.size), np.argmin(np.abs(d), axis=1)]


@dataclass(frozen=True)
class AttentionBeatMass:
    """``fraction``: attention mass near beats; ``uniform_fraction``: the same under uniform attention."""

    fraction: float
    uniform_fraction: float

    @property
    def ratio(self) -> float:
        """``fraction / uniform_fraction``: > 1 means the attention concentrates on beats, 1 that it ignores
        them; NaN when no audio frame lies near a beat (both fractions are then 0)."""
        if self.uniform_fraction == 0:
            return float("nan")
        return self.fraction / self.uniform_fraction


def attention_beat_mass(attn, music_beats_s, audio_fps: float = AUDIO_FPS, window_s: float = 0.1) -> AttentionBeatMass:
    """Attention mass on audio frames within ``±window_s`` seconds of a beat (unitless fractions).

    ``attn``: ``(Nq, La)`` weights (any leading axes, e.g. heads, are pooled); ``music_beats_s``: beat times (s)
    on the audio clock of the context (time 0 = audio frame 0).
    """
    a = _attention(attn)
    total = a.sum()
    if total <= 0:
        raise MetricError("the attention weights sum to zero")
    fps = positive(audio_fps, "audio frame rate")
    window = float(window_s)
    if not np.isfinite(window) or window < 0:
        raise MetricError(f"the beat window must be >= 0 seconds, got {window_s!r}")
    times = np.arange(a.shape[1]) / fps
    near = np.abs(_offset_to_nearest(times, _beats(music_beats_s))) <= window + 1e-9
    return AttentionBeatMass(fraction=float(a[:, near].sum() / total), uniform_fraction=float(near.mean()))


def attention_on_beat_curve(attn, music_beats_s, audio_fps: float = AUDIO_FPS,
                            max_offset_s: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Mean attention weight vs signed offset from the nearest beat.

    Returns ``(offsets_s, mean_weight)``: offsets are whole audio frames ``-M..M`` (``M = round(max_offset_s *
    audio_fps)``) expressed in seconds; ``mean_weight[i]`` is the mean weight (over queries and over the audio
    frames at that offset) — NaN where no audio frame lies at that offset. Frames farther than ``M`` from every
    beat are left out.
    """
    a = _attention(attn)
    fps = positive(audio_fps, "audio frame rate")
    m = int(round(positive(max_offset_s, "maximum offset") * fps))
    times = np.arange(a.shape[1]) / fps
    offset = np.round(_offset_to_nearest(times, _beats(music_beats_s)) * fps).astype(np.int64)
    per_frame = a.mean(axis=0)
    bins = np.arange(-m, m + 1)
    curve = np.full(bins.size, np.nan)
    for i, o in enumerate(bins):
        sel = offset == o
        if sel.any():
            curve[i] = per_frame[sel].mean()
    return bins / fps, curve
