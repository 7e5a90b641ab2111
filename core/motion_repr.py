"""The paper's motion features: root-relative joint positions plus the root translation (3J per frame).

Feature layout per frame, joint-major: slot 0 holds the root's world position, slot j > 0 holds
``p_j - p_root``. Both directions are exact inverses, in numpy and in torch (differentiable, so the
kinematic losses can run on the network's ``M0_hat``).
"""
from __future__ import annotations

import numpy as np


def positions_to_features(positions):
    """``(..., N, J, 3)`` world positions -> ``(..., N, 3J)`` features. Works on numpy and torch."""
    root = positions[..., :1, :]
    rel = positions[..., 1:, :] - root
    if isinstance(positions, np.ndarray):
        feats = np.concatenate([root, rel], axis=-2)
    else:
        import torch
        feats = torch.cat([root, rel], dim=-2)
    return feats.reshape(*positions.shape[:-2], positions.shape[-2] * 3)


def features_to_positions(features):
    """``(..., N, 3J)`` features -> ``(..., N, J, 3)`` world positions. Works on numpy and torch."""
    f = features.reshape(*features.shape[:-1], features.shape[-1] // 3, 3)
    root = f[..., :1, :]
    if isinstance(f, np.ndarray):
        return np.concatenate([root, f[..., 1:, :] + root], axis=-2)
    import torch
    return torch.cat([root, f[..., 1:, :] + root], dim=-2)


def floor_offset(root):
    """``(..., 3)`` root positions -> the same on the floor (height 0): subtracted, it moves the root to x = z = 0
    with the height kept, where the training crops start (motion is the same anywhere on the floor). A copy, so
    that ``p -= floor_offset(p[0, 0])`` is safe. Works on numpy and torch."""
    off = root.clone() if not isinstance(root, np.ndarray) and hasattr(root, "clone") else np.array(root, copy=True)
    off[..., 1] = 0
    return off


class Normalizer:
    """Per-feature mean/std standardisation; the statistics travel inside the checkpoint config."""

    def __init__(self, mean, std, eps: float = 1e-4):
        self.mean = np.asarray(mean, dtype=np.float32)
        self.std = np.maximum(np.asarray(std, dtype=np.float32), eps)
        if self.mean.shape != self.std.shape or self.mean.ndim != 1:
            raise ValueError(f"normalisation mean {self.mean.shape} and std {self.std.shape} must be equal 1-D shapes")

    @classmethod
    def fit(cls, features: np.ndarray) -> Normalizer:
        """Statistics over all frames of ``(..., 3J)`` features."""
        f = np.asarray(features, dtype=np.float64).reshape(-1, features.shape[-1])
        return cls(f.mean(0), f.std(0))

    @property
    def n_features(self) -> int:
        return self.mean.shape[0]

    def _stats(self, like):
        if isinstance(like, np.ndarray):
            return self.mean, self.std
        import torch
        return (torch.as_tensor(self.mean, device=like.device, dtype=like.dtype),
                torch.as_tensor(self.std, device=like.device, dtype=like.dtype))

    def normalize(self, features):
        """``(..., 3J)`` -> standardised, numpy or torch."""
        mean, std = self._stats(features)
        return (features - mean) / std

    def denormalize(self, features):
        mean, std = self._stats(features)
        return features * std + mean

    def to_dict(self) -> dict:
        return {"mean": self.mean.tolist(), "std": self.std.tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> Normalizer:
        try:
            return cls(d["mean"], d["std"])
        except KeyError as e:
            raise ValueError(f"normalisation block lacks the key {e.args[0]!r}") from None
