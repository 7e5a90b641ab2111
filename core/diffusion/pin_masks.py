"""Random pin masks for training a ``pin_input`` model: the kinds of pins a user sets in the editor.

A sample drawn with pins sees a frame-by-slot mask of one of these kinds (slot 0 = the root's world position,
slot j > 0 = joint j relative to the root, as in :mod:`core.constraints`):

- ``keyframes``: whole poses every k frames (k from 4 to 60, random phase, the last frame sometimes too);
- ``seed``: the first frames (forecasting), sometimes with the last frames too (a transition);
- ``sparse``: whole poses at random frames;
- ``joints``: a few joint tracks (with or without the root), on every frame or every k frames;
- ``root``: the root's trajectory, on every frame or every k frames.

The draws come from one ``numpy`` generator seeded from the caller's torch generator, so a seeded training
run draws the same masks on any device.
"""
from __future__ import annotations

import numpy as np
import torch

KINDS = ("keyframes", "seed", "sparse", "joints", "root")
KIND_P = (0.40, 0.20, 0.10, 0.15, 0.15)


def _every(n: int, rng: np.random.Generator, lo: int = 4, hi: int = 60) -> np.ndarray:
    k = int(rng.integers(lo, hi + 1))
    frames = np.zeros(n, dtype=bool)
    frames[int(rng.integers(0, k)) % n::k] = True
    if rng.random() < 0.5:
        frames[-1] = True
    return frames


def slot_mask(n_frames: int, n_joints: int, rng: np.random.Generator, kind: str | None = None) -> np.ndarray:
    """``(n_frames, n_joints)`` bool: one random mask of ``kind`` (drawn from :data:`KINDS` when None)."""
    if n_frames < 1 or n_joints < 1:
        raise ValueError(f"a pin mask needs at least one frame and one joint, got {n_frames} x {n_joints}")
    if kind is None:
        kind = KINDS[int(rng.choice(len(KINDS), p=KIND_P))]
    mask = np.zeros((n_frames, n_joints), dtype=bool)
    if kind == "keyframes":
        mask[_every(n_frames, rng)] = True
    elif kind == "seed":
        mask[:int(rng.integers(1, max(2, int(0.6 * n_frames)) + 1))] = True
        if rng.random() < 0.3:
            mask[n_frames - int(rng.integers(1, max(2, int(0.3 * n_frames)) + 1)):] = True
    elif kind == "sparse":
        frames = rng.random(n_frames) < rng.uniform(0.01, 0.15)
        frames[int(rng.integers(0, n_frames))] = True
        mask[frames] = True
    elif kind == "joints":
        joints = rng.choice(np.arange(1, n_joints), size=int(rng.integers(1, min(6, n_joints - 1) + 1)),
                            replace=False) if n_joints > 1 else np.array([0])
        if rng.random() < 0.5:
            joints = np.append(joints, 0)
        frames = np.ones(n_frames, dtype=bool) if rng.random() < 0.5 else _every(n_frames, rng)
        mask[np.ix_(frames, joints)] = True
    elif kind == "root":
        frames = np.ones(n_frames, dtype=bool) if rng.random() < 0.5 else _every(n_frames, rng)
        mask[frames, 0] = True
    else:
        raise ValueError(f"unknown pin-mask kind {kind!r}; choose one of {', '.join(KINDS)}")
    return mask


def training_pin_mask(batch: int, n_features: int, n_frames: int, p: float,
                      generator: torch.Generator | None = None) -> torch.Tensor:
    """``(B, C, N)`` bool feature mask: each sample pinned with probability ``p`` (a random kind), else empty."""
    if n_features % 3:
        raise ValueError(f"{n_features} features is not 3 per joint")
    seed = int(torch.randint(0, 2 ** 62, (1,), generator=generator))
    rng = np.random.default_rng(seed)
    out = np.zeros((batch, n_features, n_frames), dtype=bool)
    for i in range(batch):
        if rng.random() < p:
            out[i] = np.repeat(slot_mask(n_frames, n_features // 3, rng), 3, axis=1).T
    return torch.from_numpy(out)
