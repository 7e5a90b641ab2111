"""Is a retargeted motion a person of a person's size, moving at a person's pace? Measures for the sources'
checks (``scripts/check_motion_sources.py``) and the multi-source corpus (:mod:`core.data.motion_corpus`).

A loader's unit guess or a conversion's own scaling can leave a body 1.37 m tall (the CMU salsa files as read);
mixed with 1.7 m bodies it teaches the in-betweener the wrong stride for a given pose, so each source's scale
is checked before training, on bone lengths (a crawl or a climb has no standing frame to measure).
"""
from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.signal import find_peaks

from core.data.retarget import IDX, estimate_height

HEIGHT_RANGE_M = (1.5, 1.95)      # people, not units: two ballroom dancers measure 1.85-1.86 m (0.91 m legs)
LEG_RANGE_M = (0.68, 0.98)        # hip to ankle (SMPL's 1.7 m body: 0.81 m)


class BodyScaleError(ValueError):
    """A motion whose body is not of a person's size (its units or its conversion's scale are wrong)."""


def leg_length(positions: np.ndarray) -> float:
    """Median hip-knee-ankle length of both legs, metres."""
    p = np.asarray(positions, dtype=np.float64)
    out = []
    for side in ("left", "right"):
        hip, knee, ankle = (p[:, IDX[f"{side}_{j}"]] for j in ("hip", "knee", "ankle"))
        out.append(np.linalg.norm(knee - hip, axis=-1) + np.linalg.norm(ankle - knee, axis=-1))
    return float(np.median(np.concatenate(out)))


def body_measures(positions: np.ndarray) -> dict[str, float]:
    """``height_m`` (from the bones, SMPL's proportions), ``leg_m``, and ``head_p90_m``: the head joint's height
    above the lowest foot, 90th percentile over frames (a standing body's head is about 1.5-1.65 m up)."""
    p = np.asarray(positions, dtype=np.float64)
    if p.ndim != 3 or p.shape[1:] != (22, 3) or p.shape[0] < 1:
        raise BodyScaleError(f"body measures need SMPL22 positions (frames, 22, 3), got {p.shape}")
    feet = p[:, [IDX["left_ankle"], IDX["right_ankle"], IDX["left_foot"], IDX["right_foot"]], 1].min(axis=1)
    head = p[:, IDX["head"], 1] - feet
    return {"height_m": float(estimate_height(p)), "leg_m": leg_length(p), "head_p90_m": float(np.percentile(head, 90))}


def check_body_scale(name: str, positions: np.ndarray) -> dict[str, float]:
    """:func:`body_measures`, or :class:`BodyScaleError` naming the source when its body is not a person's size."""
    m = body_measures(positions)
    lo, hi = HEIGHT_RANGE_M
    llo, lhi = LEG_RANGE_M
    if not (lo <= m["height_m"] <= hi and llo <= m["leg_m"] <= lhi):
        raise BodyScaleError(f"{name}: the body measures {m['height_m']:.2f} m tall with {m['leg_m']:.2f} m legs, "
                             f"not a person's {lo}-{hi} m / {llo}-{lhi} m: its units or scale are wrong")
    return m


def foot_swings(positions: np.ndarray, fps: float) -> dict[str, float]:
    """How fast the feet step, read at ``fps``: ``swings_per_s`` (peaks of each ankle's horizontal speed, both feet:
    one a step) and ``swing_speed_p99_mps`` (the 99th percentile of the ankles' speed)."""
    p = np.asarray(positions, dtype=np.float64)
    if p.shape[0] < 8:
        raise BodyScaleError(f"a step rate needs at least 8 frames, got {p.shape[0]}")
    count, speeds = 0, []
    for side in ("left_ankle", "right_ankle"):
        a = p[:, IDX[side]]
        v = gaussian_filter1d(np.linalg.norm(np.diff(a[:, [0, 2]], axis=0), axis=-1) * fps, 2.0)
        speeds.append(gaussian_filter1d(np.linalg.norm(np.diff(a, axis=0), axis=-1) * fps, 2.0))
        # a swing: a speed peak standing out by a third of the foot's typical peak (frame counts only: the
        # count must not depend on the rate it is read at, which is the question)
        peaks, _ = find_peaks(v, prominence=float(np.percentile(v, 95)) / 3.0, distance=3)
        count += peaks.size
    seconds = (p.shape[0] - 1) / fps
    return {"swings_per_s": count / seconds, "swing_speed_p99_mps": float(np.percentile(np.concatenate(speeds), 99))}


def forward_sway_hz(positions: np.ndarray, fps: float, lo_hz: float = 0.15, hi_hz: float = 3.0) -> float:
    """The strongest frequency of the pelvis's sway along the body's own facing (its floor travel, a 3 s running
    mean, removed), read at ``fps``: a salsa basic goes forward and back once in eight beats."""
    from scipy.ndimage import uniform_filter1d

    from core.data.augment import heading
    p = np.asarray(positions, dtype=np.float64)
    if p.shape[0] < 4 * fps:
        raise BodyScaleError(f"a sway frequency needs at least 4 s of motion, got {p.shape[0] / fps:.1f} s")
    h = heading(p)
    root = p[:, 0, [0, 2]]
    rel = root - uniform_filter1d(root, int(3 * fps), axis=0, mode="nearest")
    fwd = rel[:, 0] * np.sin(h) + rel[:, 1] * np.cos(h)
    power = np.abs(np.fft.rfft((fwd - fwd.mean()) * np.hanning(fwd.size))) ** 2
    freq = np.fft.rfftfreq(fwd.size, 1.0 / fps)
    band = (freq > lo_hz) & (freq < hi_hz)
    return float(freq[band][np.argmax(power[band])])
