"""Spreading the correction a pin makes to its free neighbours: the ``propagate`` pin enforcement.

Replacing pinned entries, in ``x_t`` (the paper, Sec. 4.4) or in ``M0_hat``, changes those entries only. A model
that does not follow them (a small or young one, or a few-step solver that leaves it little room to adjust)
keeps its own values next to a pin, and the motion jumps there: a spike at a keyframe, a seam after seed frames.

Here the correction at the pinned entries, ``r = known - M0_hat``, is carried to the free frames of the same
feature channel: linearly between two pinned frames, and with a raised-cosine fade to zero over ``fade``
frames before the first and after the last pin. The corrected ``M0_hat`` equals the known values at the pins
(as ``replace_x0``) and is continuous in position next to them; the cosine's zero slope at the pin leaves the
model's own velocity there, so a forecast leaves its seed without a jolt. Applied at every step, the model
denoises the corrected motion further, so the detail between pins is the model's, the drift is removed.

This is the "delta" idea of motion in-betweening (predict the motion relative to an interpolation of the
known frames) applied inside the reverse process, without training anything for it.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch


def fade(distance: np.ndarray, frames: int) -> np.ndarray:
    """Raised cosine: 1 at distance 0, 0 from ``frames`` on; zero slope at both ends."""
    if frames <= 0:
        return np.zeros_like(distance, dtype=np.float64)
    d = np.clip(np.asarray(distance, dtype=np.float64) / frames, 0.0, 1.0)
    return 0.5 * (1.0 + np.cos(np.pi * d))


def _pattern_weights(pinned: np.ndarray, fade_frames: int) -> tuple[np.ndarray, ...]:
    """For one channel's pinned frames ``(N,)`` bool: per frame the two pins it reads and their weights."""
    n = pinned.shape[0]
    t = np.arange(n)
    pins = np.flatnonzero(pinned)
    # The nearest pin at or before / at or after each frame (-1 / n where there is none).
    left = np.maximum.accumulate(np.where(pinned, t, -1))
    right = np.minimum.accumulate(np.where(pinned, t, n)[::-1])[::-1]
    ia, ib = np.clip(left, 0, n - 1), np.clip(right, 0, n - 1)
    wa, wb = np.zeros(n), np.zeros(n)
    inside = (left >= 0) & (right < n)
    gap = np.maximum(right - left, 1)
    wa[inside] = np.where(right == left, 1.0, (right - t) / gap)[inside]
    wb[inside] = np.where(right == left, 0.0, (t - left) / gap)[inside]
    before, after = right < n, left >= 0
    head = ~inside & before                     # frames before the first pin
    tail = ~inside & after                      # frames after the last pin
    wb[head] = fade(pins[0] - t[head], fade_frames)
    wa[tail] = fade(t[tail] - pins[-1], fade_frames)
    return ia, wa, ib, wb


@dataclass
class Propagator:
    """Precomputed for one feature mask ``(N, C)``: channel groups sharing the same pinned frames."""

    groups: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]]   # chans, ia, wa, ib, wb
    _torch: dict = field(default_factory=dict, repr=False)   # (device, dtype) -> the groups as tensors

    @classmethod
    def from_mask(cls, fmask: np.ndarray, fade_frames: int) -> Propagator:
        fmask = np.asarray(fmask, dtype=bool)
        if fmask.ndim != 2:
            raise ValueError(f"the feature mask must be (frames, channels), got shape {fmask.shape}")
        patterns, inverse = np.unique(fmask.T, axis=0, return_inverse=True)
        groups = []
        for g, pattern in enumerate(patterns):
            if pattern.any():
                chans = np.flatnonzero(inverse.reshape(-1) == g)
                groups.append((chans, *_pattern_weights(pattern, int(fade_frames))))
        return cls(groups)

    def spread(self, residual: np.ndarray) -> np.ndarray:
        """``residual (..., N, C)`` (read at pinned entries only) -> the correction for every entry."""
        r = np.asarray(residual, dtype=np.float64)
        out = np.zeros_like(r)
        for chans, ia, wa, ib, wb in self.groups:
            rc = r[..., chans]
            out[..., chans] = rc[..., ia, :] * wa[:, None] + rc[..., ib, :] * wb[:, None]
        return out

    def spread_torch(self, residual: torch.Tensor) -> torch.Tensor:
        """Channels-first ``residual (B, C, N)`` -> the correction, same layout, dtype and device."""
        out = torch.zeros_like(residual)
        for c, ia, wa, ib, wb in self._tensors(residual.device, residual.dtype):
            rc = residual.index_select(1, c)
            out.index_copy_(1, c, rc.index_select(2, ia) * wa + rc.index_select(2, ib) * wb)
        return out

    def _tensors(self, device, dtype) -> list[tuple[torch.Tensor, ...]]:
        """The groups as tensors, made once per device and dtype (``spread_torch`` runs every step)."""
        key = (device, dtype)
        if key not in self._torch:
            self._torch[key] = [(torch.as_tensor(c, device=device), torch.as_tensor(ia, device=device),
                                 torch.as_tensor(wa, dtype=dtype, device=device),
                                 torch.as_tensor(ib, device=device), torch.as_tensor(wb, dtype=dtype, device=device))
                                for c, ia, wa, ib, wb in self.groups]
        return self._torch[key]
