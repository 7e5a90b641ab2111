"""Kinetic motion features (the ``k`` of FID_k / Div_k), as in the AIST++ API and every paper that reports FID_k.

Definition: ``aist_plusplus/features/kinetic.py`` (``extract_kinetic_features``, ``KineticFeatures``) with
``aist_plusplus/features/utils.py`` (``calc_average_velocity_horizontal``/``_vertical``,
``calc_average_acceleration``), from fairmotion (Gopinath & Won 2020) after Onuma et al. (2008); the same
file is copied into Bailando (``utils/features/kinetic.py``) and EDGE (``eval/features/kinetic.py``).

For every joint, three numbers, concatenated joint by joint (``[h_0, v_0, e_0, h_1, ...]``, 72-d for SMPL24,
66-d for SMPL22):

- ``h``: mean over frames i = 1..N-1 of ``|vbar_i|^2`` restricted to the horizontal plane (X, Z), where
  ``vbar_i`` is the mean of the backward differences ``(p_k - p_(k-1)) / dt`` over ``k in [i-2, i+2]``
  clipped to ``1..N-1`` (sliding window 2). Units m^2/s^2 (the reference drops the 1/2 of kinetic energy).
- ``v``: the same with the vertical (Y) component only. m^2/s^2.
- ``e`` ("energy expenditure"): mean over i = 1..N-1 of ``|abar_i|``, ``abar_i`` the mean of the second
  differences ``(p_(k+1) - 2 p_k + p_(k-1)) / dt^2`` over ``k in [i-2, i+2]`` clipped to ``1..N-2``. m/s^2.

``dt = 1 / fps``. The AIST++ class defaults to ``frame_time=1/60`` (AIST++ is 60 fps), Bailando's copy to 1/30,
EDGE passes ``1/fps``; here it is always the motion's own frame rate. The features are invariant to a constant
translation, so the root-relative-to-first-frame shift Bailando applies first (``calc_and_save_feats``)
changes nothing. The loops of the reference are vectorised; the values are identical.
"""
from __future__ import annotations

import numpy as np

from core.metrics.checks import MetricError, positions_array, positive
from core.skeleton import SMPL22

SLIDING_WINDOW = 2  # KineticFeatures(sliding_window=2)


def _window_sums(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Sum of ``x[lo..hi]`` (inclusive) along axis 0 for each pair, via a cumulative sum."""
    c = np.concatenate([np.zeros((1,) + x.shape[1:]), np.cumsum(x, axis=0)], axis=0)
    return c[hi + 1] - c[lo]


def kinetic_features(positions, fps: float = 30.0, sliding_window: int = SLIDING_WINDOW) -> np.ndarray:
    """``(N, J, 3)`` world positions (m, Y up) -> ``(3J,)`` kinetic features (see module docstring).

    Needs at least 3 frames (the acceleration window is empty below that).
    """
    p = positions_array(positions, min_frames=3)
    dt = 1.0 / positive(fps, "fps")
    w = int(sliding_window)
    if w < 0:
        raise MetricError(f"sliding window must be >= 0 frames, got {sliding_window}")
    n = p.shape[0]
    i = np.arange(1, n)  # the reference loops over i = 1..N-1

    # Backward differences d[k] = p[k] - p[k-1], stored at index k-1 for k = 1..N-1.
    d = np.diff(p, axis=0)
    lo = np.maximum(1, i - w)
    hi = np.minimum(n - 1, i + w)
    count = (hi - lo + 1).astype(np.float64)
    vbar = _window_sums(d, lo - 1, hi - 1) / (count[:, None, None] * dt)  # (N-1, J, 3) m/s
    horizontal = np.mean(vbar[..., 0] ** 2 + vbar[..., 2] ** 2, axis=0)
    vertical = np.mean(vbar[..., 1] ** 2, axis=0)

    # Second differences a[k] = p[k+1] - 2 p[k] + p[k-1], stored at index k-1 for k = 1..N-2.
    a = p[2:] - 2.0 * p[1:-1] + p[:-2]
    lo_a = np.maximum(1, i - w)
    hi_a = np.minimum(n - 2, i + w)
    count_a = (hi_a - lo_a + 1).astype(np.float64)
    abar = _window_sums(a, lo_a - 1, hi_a - 1) / (count_a[:, None, None] * dt * dt)  # (N-1, J, 3) m/s^2
    expenditure = np.mean(np.linalg.norm(abar, axis=-1), axis=0)

    return np.stack([horizontal, vertical, expenditure], axis=-1).reshape(-1)


def smpl22_view(positions, skeleton) -> np.ndarray:
    """The 22 SMPL body joints of an SMPL22 or SMPL24 motion (SMPL22 is SMPL24 without the two hands).

    Use it to compare kinetic features across the two skeletons (66-d on both sides).
    """
    if tuple(skeleton.joint_names[:22]) != SMPL22.joint_names:
        raise MetricError(f"skeleton {skeleton.name!r} is not an SMPL body; kinetic features compare SMPL22/SMPL24")
    p = positions_array(positions, n_joints=skeleton.n_joints)
    return p[:, :22]
