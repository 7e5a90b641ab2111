"""Does a dance follow the music's tempo? Three measures of a motion's pace, and their anchors.

A check is only as good as its anchor: each measure is also run on the real test dances put through the same
manipulation (the real motion played at the stretched song's rate), so that the number a model must reach is
what real dancing gives, measured by the same code. On the Dance-with-Melody test windows stretched by
1.25 / 0.8 = 1.5625x:

- **speed minima per second** (:func:`core.evaluation.style.step_rate`, the previous tempo check): 1.08 on
  the real dances, so it barely sees tempo (smoothing merges minima, and fast passages lose small ones);
- **mean joint speed**: ``|p[t+1] - p[t]| * fps`` averaged over frames and joints; 1.56 on the real dances
  (exactly the rate, by construction);
- **speed centroid**: the power spectrum of the per-frame mean joint speed minus its mean, Hann-windowed, and
  its centroid over 0.25-4 Hz; about 1.34 on the real dances (the band's edges and the window pull it in).
"""
from __future__ import annotations

import numpy as np

from core.evaluation.style import step_rate

BAND_HZ = (0.25, 4.0)
MEASURES = ("minima_rate", "mean_speed", "speed_centroid")


def _speed(positions: np.ndarray, fps: float) -> np.ndarray:
    p = np.asarray(positions, dtype=np.float64)
    if p.ndim != 3 or p.shape[0] < 2:
        raise ValueError(f"a pace measure needs (frames >= 2, joints, 3) positions, got {p.shape}")
    return np.linalg.norm(np.diff(p, axis=0), axis=-1).mean(axis=1) * float(fps)


def mean_joint_speed(positions, fps: float = 30.0) -> float:
    """Mean over frames and joints of ``|p[t+1] - p[t]| * fps``, m/s."""
    return float(_speed(positions, fps).mean())


def speed_centroid(positions, fps: float = 30.0, band=BAND_HZ) -> float:
    """Centroid (Hz) over ``band`` of the Hann-windowed power spectrum of the per-frame mean joint speed minus
    its mean; NaN for a motion without power in the band."""
    s = _speed(positions, fps)
    s = (s - s.mean()) * np.hanning(s.size)
    power = np.abs(np.fft.rfft(s)) ** 2
    f = np.fft.rfftfreq(s.size, 1.0 / float(fps))
    inside = (f >= band[0]) & (f <= band[1])
    total = power[inside].sum()
    return float((f[inside] * power[inside]).sum() / total) if total > 0 else float("nan")


def pace(positions, fps: float = 30.0) -> dict:
    """The three measures of one motion (module docstring)."""
    return {"minima_rate": step_rate(positions, fps), "mean_speed": mean_joint_speed(positions, fps),
            "speed_centroid": speed_centroid(positions, fps)}


def played_at(positions, start: int, n_frames: int, rate: float) -> np.ndarray:
    """``n_frames`` of a real motion from frame ``start`` played ``rate`` times as fast (linear resampling: FFT
    resampling rings at the ends); the start moves back where the motion is too short for the rate."""
    p = np.asarray(positions, dtype=np.float64)
    span = (n_frames - 1) * rate
    start = max(0.0, min(float(start), p.shape[0] - 1 - span))
    f = start + np.arange(n_frames) * rate
    i0 = np.clip(np.floor(f).astype(np.int64), 0, p.shape[0] - 1)
    i1 = np.minimum(i0 + 1, p.shape[0] - 1)
    w = (f - i0)[:, None, None]
    return ((1 - w) * p[i0] + w * p[i1]).astype(np.float32)


def ratio_summary(slow: list[dict], fast: list[dict], groups: list[str]) -> dict:
    """Per measure, the ratio fast / slow of each pair, averaged within each group (a song), then the mean and
    standard error over groups: ``{measure: {"ratio", "se", "groups"}}``."""
    out = {}
    for m in MEASURES:
        per: dict[str, list[float]] = {}
        for a, b, g in zip(slow, fast, groups, strict=True):
            if np.isfinite(a[m]) and np.isfinite(b[m]) and a[m] > 0:
                per.setdefault(g, []).append(b[m] / a[m])
        vals = np.array([np.mean(v) for v in per.values()], dtype=np.float64)
        se = float(vals.std(ddof=1) / np.sqrt(vals.size)) if vals.size > 1 else float("nan")
        out[m] = {"ratio": float(vals.mean()) if vals.size else float("nan"), "se": se, "groups": int(vals.size)}
    return out
