"""Fixtures of the diffusion tests; the fake denoisers live in diffusion_fakes.py."""
from __future__ import annotations

import numpy as np
import pytest
from diffusion_fakes import _rot, fk, symmetric_offsets

from core.diffusion import NoiseSchedule
from core.motion_repr import Normalizer


@pytest.fixture
def schedule():
    return NoiseSchedule()


@pytest.fixture
def unit_normalizer():
    """Two joints (6 features), identity normalisation."""
    return Normalizer(np.zeros(6), np.ones(6))


@pytest.fixture
def skewed_normalizer():
    """Two joints with non-trivial statistics, so normalisation bugs show."""
    rng = np.random.default_rng(3)
    return Normalizer(rng.normal(size=6) * 0.5, rng.uniform(0.2, 1.5, size=6))


@pytest.fixture
def rigid_motion():
    """(N, 22, 3) FK of random rotations on the symmetric SMPL22 skeleton, and its offsets."""
    rng = np.random.default_rng(0)
    n = 12
    rot = _rot(rng.normal(scale=0.6, size=(n, 22, 3)))
    root = np.cumsum(rng.normal(scale=0.05, size=(n, 3)), axis=0) + np.array([0, 0.9, 0])
    off = symmetric_offsets()
    return fk(rot, off, root), rot, root, off
