"""Beat Alignment Score (BAS): how well the dancer's kinematic beats fall on the music beats.

MoFusion (Dabral et al., CVPR 2023), eq. (10), after AI Choreographer (Li et al., ICCV 2021)::

    BAS = 1/|B| * sum_i exp( -min_j ||t_i - t_j'||^2 / (2 sigma^2) ),   sigma = 3 frames,

with times in frames at the motion frame rate. A *kinematic (motion) beat* is a local minimum of the joint
speed (the dancer briefly stops). Two incompatible implementations are in public use and are both given here:

``bas_fact``  (FACT / AIST++: ``liruilong940607/mint: tools/calculate_beat_scores.py``, ``motion_peak_onehot`` and
    ``alignment_score``): the *unsmoothed* speed envelope ``e[i] = sum_j |p_i,j - p_(i-1),j|`` with
    ``e[0] = 0``; a frame is a motion beat when it is the strict minimum of the ``order`` frames on each side
    (``order=10`` at 60 fps in the reference, i.e. 1/6 s; here ``round(fps / 6)`` unless given). The score
    averages over the **motion beats** the distance to the nearest music beat, so extra motion beats away
    from the music lower it. No motion beat gives 0.

``bas_bailando``  (Bailando, Siyao et al., CVPR 2022: ``utils/metrics_new.py`` / ``utils/beat_align_score.py``,
    ``calc_db`` and ``BA``): the speed ``v[k] = mean_j |p_(k+1),j - p_k,j|`` (length N-1) is smoothed by
    ``scipy.ndimage.gaussian_filter(v, 5)`` and every strict local minimum (``argrelextrema(v, np.less)``,
    order 1) is a motion beat. The score averages over the **music beats** (``get_mb`` keeps those with frame
    index < N-1) the distance to the nearest motion beat, so extra motion beats cost nothing.

The two envelopes are indexed one frame apart: FACT's ``e[i]`` is the speed *into* frame ``i``, Bailando's
``v[k]`` the speed *out of* frame ``k``; the same physical stop is therefore reported one frame later by FACT.
Both are reproduced as published. The sum over joints (FACT) and the mean (Bailando) have the same minima.
Music beats are given in seconds and placed on the frame grid by ``round(t * fps)``.
"""
from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter

from core.metrics.checks import MetricError, positions_array, positive

PAPER_SIGMA_FRAMES = 3.0  # MoFusion eq. (10); also the FACT and Bailando code (2 * 9 = 2 sigma^2)
BAILANDO_SMOOTH_SIGMA = 5.0  # scipy.ndimage.gaussian_filter(kinetic_vel, 5) in Bailando's calc_db


def fact_order(fps: float) -> int:
    """FACT's local-minimum neighbourhood: 10 frames at 60 fps, i.e. 1/6 s, at least 1 frame."""
    return max(1, int(round(positive(fps, "fps") / 6.0)))


def speed_envelope(positions, convention: str = "fact") -> np.ndarray:
    """Mean joint speed per frame in metres per frame.

    ``convention="fact"``: length N, ``e[0] = 0``, ``e[i]`` the speed from frame i-1 to i (FACT pads a zero
    velocity at frame 0). ``convention="bailando"``: length N-1, ``v[k]`` the speed from frame k to k+1.
    """
    p = positions_array(positions, min_frames=2)
    speed = np.linalg.norm(np.diff(p, axis=0), axis=-1).mean(axis=-1)
    if convention == "fact":
        return np.concatenate([[0.0], speed])
    if convention == "bailando":
        return speed
    raise MetricError(f"unknown speed convention {convention!r}; choose 'fact' or 'bailando'")


def motion_beat_frames(positions, fps: float = 30.0, smooth: bool | float = False,
                       order: int | None = None) -> np.ndarray:
    """Frame indices of the kinematic beats.

    ``smooth=False`` is FACT's definition (unsmoothed envelope, ``order`` defaulting to :func:`fact_order`).
    ``smooth=True`` is Bailando's (Gaussian sigma 5 frames, order 1); a number is a custom Gaussian sigma in
    frames with Bailando's indexing. See the module docstring for the one-frame index difference.
    """
    positive(fps, "fps")
    if smooth is False or smooth is None:
        env = speed_envelope(positions, "fact")
        k = fact_order(fps) if order is None else int(order)
    else:
        sigma = BAILANDO_SMOOTH_SIGMA if smooth is True else positive(smooth, "smoothing sigma")
        env = gaussian_filter(speed_envelope(positions, "bailando"), sigma)
        k = 1 if order is None else int(order)
    if k < 1:
        raise MetricError(f"the local-minimum neighbourhood 'order' must be at least 1 frame, got {order}")
    if env.shape[0] < 3:
        return np.zeros(0, dtype=np.int64)
    return _strict_local_minima(env, k)


def _strict_local_minima(x: np.ndarray, order: int) -> np.ndarray:
    """Indices where ``x`` is below every value within ``order`` samples (edges clipped): scipy's
    ``argrelextrema(x, np.less, order=order)``, in numpy, since importing scipy.signal for it put 50 MB of
    scipy into every process that reads a motion's beats (the editor's metrics)."""
    n = len(x)
    idx = np.arange(n)
    keep = np.ones(n, dtype=bool)
    for s in range(1, order + 1):
        keep &= x < x[np.minimum(idx + s, n - 1)]
        keep &= x < x[np.maximum(idx - s, 0)]
        if not keep.any():
            break
    return np.flatnonzero(keep).astype(np.int64)


def motion_beats(positions, fps: float = 30.0, smooth: bool | float = False, order: int | None = None) -> np.ndarray:
    """Kinematic beat times in seconds (frame index / fps); arguments as :func:`motion_beat_frames`."""
    return motion_beat_frames(positions, fps, smooth, order) / float(fps)


def music_beat_frames(music_beats_s, fps: float, n_frames: int) -> np.ndarray:
    """Music beat times (s) -> sorted unique frame indices ``round(t * fps)`` within ``[0, n_frames)``."""
    b = np.asarray(music_beats_s, dtype=np.float64).reshape(-1)
    if not np.isfinite(b).all():
        raise MetricError("music beat times contain NaN or infinite values")
    idx = np.round(b * positive(fps, "fps")).astype(np.int64)
    return np.unique(idx[(idx >= 0) & (idx < n_frames)])


def alignment(from_frames, to_frames, sigma: float = PAPER_SIGMA_FRAMES) -> float:
    """``mean_i exp(-min_j (from_i - to_j)^2 / (2 sigma^2))`` over ``from_frames`` (eq. 10; frames)."""
    a = np.asarray(from_frames, dtype=np.float64).reshape(-1)
    b = np.asarray(to_frames, dtype=np.float64).reshape(-1)
    if a.size == 0 or b.size == 0:
        raise MetricError("beat alignment needs at least one beat on each side")
    s = positive(sigma, "sigma")
    d = np.min(np.abs(a[:, None] - b[None, :]), axis=1)
    return float(np.mean(np.exp(-(d ** 2) / (2.0 * s * s))))


def bas_fact(positions, music_beats_s, fps: float = 30.0, sigma: float = PAPER_SIGMA_FRAMES,
             order: int | None = None) -> float:
    """BAS as FACT/AIST++ computes it (``mint/tools/calculate_beat_scores.py``); unitless in [0, 1].

    Averaged over motion beats; 0.0 when the motion has no kinematic beat (as the reference does).
    Raises :class:`MetricError` when no music beat falls inside the motion.
    """
    p = positions_array(positions, min_frames=2)
    music = music_beat_frames(music_beats_s, fps, p.shape[0])
    if music.size == 0:
        raise MetricError("no music beat falls inside the motion's time span")
    motion = motion_beat_frames(p, fps, smooth=False, order=order)
    if motion.size == 0:
        return 0.0
    return alignment(motion, music, sigma)


def bas_bailando(positions, music_beats_s, fps: float = 30.0, sigma: float = PAPER_SIGMA_FRAMES,
                 smooth_sigma: float = BAILANDO_SMOOTH_SIGMA) -> float:
    """BAS as Bailando computes it (``utils/metrics_new.py``: ``calc_db``, ``BA``); unitless in [0, 1].

    Averaged over music beats with frame index < N-1 (``get_mb`` truncates to the speed's length); 0.0 when
    the motion has no kinematic beat (the reference would fail on an empty minimum).
    """
    p = positions_array(positions, min_frames=2)
    music = music_beat_frames(music_beats_s, fps, p.shape[0] - 1)
    if music.size == 0:
        raise MetricError("no music beat falls inside the motion's time span")
    motion = motion_beat_frames(p, fps, smooth=smooth_sigma)
    if motion.size == 0:
        return 0.0
    return alignment(music, motion, sigma)
