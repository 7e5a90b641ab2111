"""Editing metrics (MoFusion Sec. 4.4: in-betweening and seed-conditioned forecasting) and their baselines.

Errors are MPJPE: the mean over frames and joints of the Euclidean distance between generated and real joint
positions, in metres (world positions, no alignment). Baselines a generator must beat:

- in-betweening: per-joint linear interpolation between the keyframes (:func:`linear_interpolation`);
- forecasting: the zero-velocity predictor, repeating the last seed frame (:func:`zero_velocity`; Martinez et
  al., "On human motion prediction using recurrent neural networks", CVPR 2017).

:func:`seam_velocity` checks that a forecast continues without a visible jump: the speed at the seam against
the distribution of frame-to-frame speeds of a reference.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.metrics.checks import MetricError, positions_array, positive


def _keyframes(keyframe_frames, n: int) -> np.ndarray:
    k = np.unique(np.asarray(keyframe_frames, dtype=np.int64).reshape(-1))
    if k.size == 0:
        raise MetricError("at least one keyframe is needed")
    if k[0] < 0 or k[-1] >= n:
        raise MetricError(f"keyframes must lie in 0..{n - 1}, got {k[0]}..{k[-1]}")
    return k


def mpjpe(generated, real, frames=None) -> float:
    """Mean per-joint position error in metres over ``frames`` (all frames when None)."""
    g = positions_array(generated, "generated motion")
    r = positions_array(real, "real motion")
    if g.shape != r.shape:
        raise MetricError(f"generated and real motions differ in shape: {g.shape} vs {r.shape}")
    idx = np.arange(g.shape[0]) if frames is None else np.asarray(frames, dtype=np.int64)
    if idx.size == 0:
        raise MetricError("no frame to compare")
    return float(np.linalg.norm(g[idx] - r[idx], axis=-1).mean())


def inbetween_error(generated, real, keyframe_frames) -> float:
    """MPJPE (m) over the non-key frames of an in-betweening result."""
    r = positions_array(real, "real motion")
    keys = _keyframes(keyframe_frames, r.shape[0])
    free = np.setdiff1d(np.arange(r.shape[0]), keys)
    if free.size == 0:
        raise MetricError("every frame is a keyframe; nothing was in-betweened")
    return mpjpe(generated, r, free)


def linear_interpolation(real, keyframe_frames) -> np.ndarray:
    """The in-betweening baseline: each joint coordinate linearly interpolated between consecutive keyframes
    of ``real``; before the first and after the last keyframe the nearest keyframe is held. ``(N, J, 3)``, m."""
    r = positions_array(real, "real motion")
    keys = _keyframes(keyframe_frames, r.shape[0])
    t = np.arange(r.shape[0])
    flat = r.reshape(r.shape[0], -1)
    out = np.stack([np.interp(t, keys, flat[keys, c]) for c in range(flat.shape[1])], axis=1)
    return out.reshape(r.shape)


def zero_velocity(real, n_seed: int) -> np.ndarray:
    """The forecasting baseline: the ``n_seed`` seed frames of ``real``, then its last seed frame repeated."""
    r = positions_array(real, "real motion")
    n_seed = int(n_seed)
    if not 1 <= n_seed < r.shape[0]:
        raise MetricError(f"the seed must have 1..{r.shape[0] - 1} frames, got {n_seed}")
    out = r.copy()
    out[n_seed:] = r[n_seed - 1]
    return out


def forecast_error(generated, real, n_seed: int, per_frame: bool = False):
    """MPJPE (m) over the forecast frames ``n_seed..N-1``; with ``per_frame`` the ``(N - n_seed,)`` error curve."""
    g = positions_array(generated, "generated motion")
    r = positions_array(real, "real motion")
    if g.shape != r.shape:
        raise MetricError(f"generated and real motions differ in shape: {g.shape} vs {r.shape}")
    n_seed = int(n_seed)
    if not 0 <= n_seed < r.shape[0]:
        raise MetricError(f"the seed must have 0..{r.shape[0] - 1} frames, got {n_seed}")
    err = np.linalg.norm(g[n_seed:] - r[n_seed:], axis=-1).mean(axis=1)
    return err if per_frame else float(err.mean())


@dataclass(frozen=True)
class SeamVelocity:
    """Speed at a seam against a reference distribution, all in m/s (fastest joint of each transition)."""

    seam_speed: float
    p95: float
    p99: float

    @property
    def exceeds_p99(self) -> bool:
        """True when the seam is faster than 99 % of the reference's transitions: a likely visible jump."""
        return self.seam_speed > self.p99


def _max_joint_speed(p: np.ndarray, fps: float) -> np.ndarray:
    return np.linalg.norm(np.diff(p, axis=0), axis=-1).max(axis=1) * fps


def seam_velocity(motion, seam_frame: int, fps: float = 30.0, reference=None) -> SeamVelocity:
    """Speed of the transition into ``seam_frame`` (from frame ``seam_frame - 1``) vs a reference.

    The speed of a transition is its fastest joint's ``|p_i - p_(i-1)| * fps`` (m/s): a jump in one limb is
    what the eye catches. The reference distribution is the frame-to-frame speeds of ``reference`` (e.g. the
    real clip) or, when None, of ``motion`` without the seam transition. Returns its 95th/99th percentiles.
    """
    p = positions_array(motion, min_frames=3)
    fps = positive(fps, "fps")
    seam = int(seam_frame)
    if not 1 <= seam < p.shape[0]:
        raise MetricError(f"the seam frame must lie in 1..{p.shape[0] - 1}, got {seam_frame}")
    speeds = _max_joint_speed(p, fps)
    seam_speed = float(speeds[seam - 1])
    if reference is None:
        ref_speeds = np.delete(speeds, seam - 1)
    else:
        ref_speeds = _max_joint_speed(positions_array(reference, "reference motion", min_frames=2), fps)
    p95, p99 = np.percentile(ref_speeds, [95, 99])
    return SeamVelocity(seam_speed=seam_speed, p95=float(p95), p99=float(p99))
