"""Input checks shared by every metric, and the error they raise (:class:`MetricError`, a ``ValueError``)."""
from __future__ import annotations

import numpy as np


class MetricError(ValueError):
    """An input a metric cannot be computed from (wrong shape, too short, non-finite, ...)."""


def positions_array(positions, name: str = "motion", min_frames: int = 1, n_joints: int | None = None) -> np.ndarray:
    """``(N, J, 3)`` float64 copy of world joint positions, checked."""
    p = np.asarray(positions, dtype=np.float64)
    if p.ndim != 3 or p.shape[2] != 3:
        raise MetricError(f"{name} must be joint positions of shape (frames, joints, 3), got shape {p.shape}")
    if p.shape[0] < min_frames:
        raise MetricError(f"{name} has {p.shape[0]} frames; this metric needs at least {min_frames}")
    if n_joints is not None and p.shape[1] != n_joints:
        raise MetricError(f"{name} has {p.shape[1]} joints but the skeleton has {n_joints}")
    if not np.isfinite(p).all():
        raise MetricError(f"{name} contains NaN or infinite values")
    return p


def feature_matrix(feats, name: str = "features", min_rows: int = 1) -> np.ndarray:
    """``(N, D)`` float64 matrix of feature vectors, checked."""
    f = np.asarray(feats, dtype=np.float64)
    if f.ndim != 2:
        raise MetricError(f"{name} must be a (samples, dims) matrix, got shape {f.shape}")
    if f.shape[0] < min_rows:
        raise MetricError(f"{name} has {f.shape[0]} samples; this metric needs at least {min_rows}")
    if not np.isfinite(f).all():
        raise MetricError(f"{name} contain NaN or infinite values")
    return f


def positive(value, name: str) -> float:
    """``value`` as a finite positive float, or :class:`MetricError`."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise MetricError(f"{name} must be a positive number, got {value!r}") from None
    if not np.isfinite(v) or v <= 0:
        raise MetricError(f"{name} must be a positive number, got {value!r}")
    return v
