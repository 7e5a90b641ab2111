"""Frame-by-joint pins for editing: keyframes, seed frames, joint tracks.

A :class:`Constraint` pins *feature slots* (see ``core.motion_repr``): slot 0 is the root's world position,
slot ``j > 0`` joint ``j`` relative to the root. Pinning a whole frame (all slots) fixes its world pose;
pinning joint ``j`` without the root fixes its pose relative to the root, wherever the root goes. Values are
given as world positions and converted with ``positions_to_features`` when the sampler reads them.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.motion_repr import positions_to_features


def _frames(frames, n: int, what: str) -> np.ndarray:
    idx = np.atleast_1d(np.asarray(frames, dtype=np.int64)) if frames is not None else np.arange(n)
    bad = idx[(idx < -n) | (idx >= n)]
    if bad.size:
        raise ValueError(f"{what}: frame {int(bad[0])} lies outside the motion's {n} frames")
    return idx


def _positions(positions) -> np.ndarray:
    p = np.asarray(positions, dtype=np.float64)
    if p.ndim != 3 or p.shape[-1] != 3:
        raise ValueError(f"constraint positions must be world joint positions (frames, joints, 3), got {p.shape}")
    return p


@dataclass
class Constraint:
    """``mask (N, J)`` bool, True = pinned; ``values (N, J, 3)`` world positions (only pinned entries are read).

    ``values`` may also be ``(candidates, N, J, 3)``: one set of known values per candidate (long-sequence
    stitching pins each candidate to its own previous window).
    """

    mask: np.ndarray
    values: np.ndarray

    def __post_init__(self):
        self.mask = np.asarray(self.mask, dtype=bool)
        self.values = np.asarray(self.values, dtype=np.float64)
        if self.mask.ndim != 2:
            raise ValueError(f"constraint mask must be (frames, joints) bool, got shape {self.mask.shape}")
        if self.values.ndim not in (3, 4) or self.values.shape[-3:-1] != self.mask.shape or self.values.shape[-1] != 3:
            raise ValueError(f"constraint values {self.values.shape} must be (frames, joints, 3) matching the mask "
                             f"{self.mask.shape}, optionally with a leading candidates axis")
        read = self.mask.copy()
        read[:, 0] = self.mask.any(axis=1)      # root-relative pins are measured from the given root
        pinned = np.broadcast_to(read[..., None], self.values.shape)
        if not np.isfinite(self.values[pinned]).all():
            raise ValueError("constraint values contain NaN or infinite numbers at pinned frames/joints "
                             "(or at the root of a frame with a pinned joint)")

    # --- constructors ----------------------------------------------------------------------
    @classmethod
    def keyframes(cls, positions, frames) -> Constraint:
        """Whole poses (every joint, in the world) pinned at ``frames``."""
        p = _positions(positions)
        mask = np.zeros(p.shape[:2], dtype=bool)
        mask[_frames(frames, p.shape[0], "keyframes")] = True
        return cls(mask, p)

    @classmethod
    def seed_frames(cls, positions, n_seed: int) -> Constraint:
        """The first ``n_seed`` frames pinned (seed-conditioned forecasting, paper Sec. 4.4)."""
        p = _positions(positions)
        if not isinstance(n_seed, (int, np.integer)) or not 1 <= n_seed <= p.shape[0]:
            raise ValueError(f"n_seed must be an integer in [1, {p.shape[0]}], got {n_seed!r}")
        mask = np.zeros(p.shape[:2], dtype=bool)
        mask[:n_seed] = True
        return cls(mask, p)

    @classmethod
    def joints(cls, positions, joints, frames=None) -> Constraint:
        """Joint slots pinned at ``frames`` (all frames when None). Include joint 0 (the root) to pin the
        other joints in the world; otherwise they are pinned relative to the root."""
        p = _positions(positions)
        j = np.atleast_1d(np.asarray(joints, dtype=np.int64))
        if j.size == 0 or (j < 0).any() or (j >= p.shape[1]).any():
            raise ValueError(f"joints {j.tolist()} must be indices in [0, {p.shape[1] - 1}]")
        f = _frames(frames, p.shape[0], "joint constraint")
        mask = np.zeros(p.shape[:2], dtype=bool)
        mask[np.ix_(f, j)] = True
        return cls(mask, p)

    # --- combination -----------------------------------------------------------------------
    def merge(self, other: Constraint) -> Constraint:
        """Union of the pins; where both pin a slot, ``other``'s value wins."""
        if other.mask.shape != self.mask.shape:
            raise ValueError(f"cannot merge constraints of shapes {self.mask.shape} and {other.mask.shape}")
        a, b = np.broadcast_arrays(self.values, other.values)
        values = np.where(other.mask[..., None], b, a)
        return Constraint(self.mask | other.mask, values)

    def slice(self, start: int, stop: int) -> Constraint:
        """Frames ``start:stop`` (a window of a long sequence)."""
        return Constraint(self.mask[start:stop].copy(), self.values[..., start:stop, :, :].copy())

    def translated(self, offset: np.ndarray) -> Constraint:
        """World positions moved by ``offset``: ``(3,)``, or ``(candidates, 3)`` for per-candidate offsets."""
        off = np.asarray(offset, dtype=np.float64)
        if off.ndim == 1:
            return Constraint(self.mask.copy(), self.values + off)
        return Constraint(self.mask.copy(), self.values + off[:, None, None, :])

    # --- views -----------------------------------------------------------------------------
    @property
    def n_frames(self) -> int:
        return self.mask.shape[0]

    @property
    def n_joints(self) -> int:
        return self.mask.shape[1]

    @property
    def any(self) -> bool:
        return bool(self.mask.any())

    def features(self) -> np.ndarray:
        """Known features ``(N, 3J)`` or ``(K, N, 3J)`` (float64; only pinned slots are meaningful)."""
        # Unpinned slots are zeroed so garbage there (NaN) cannot leak; the root is kept on every frame with
        # a pin, since a joint pinned without its root still needs the root to form ``p_j - p_root``.
        keep = self.mask.copy()
        keep[:, 0] = self.mask.any(axis=1)
        v = np.where(np.broadcast_to(keep[..., None], self.values.shape), self.values, 0.0)
        return positions_to_features(v)

    def feature_mask(self) -> np.ndarray:
        """``(N, 3J)`` bool: the mask expanded to the three coordinates of each slot."""
        return np.repeat(self.mask, 3, axis=1)
