"""Frechet distance in closed form, FID_k/FID_g, diversity, multimodality and the text retrieval metrics."""
from __future__ import annotations

import numpy as np
import pytest
from metric_motions import still
from scipy.linalg import eigh

from core.metrics import (
    MetricError,
    div_k,
    diversity,
    fid_g,
    fid_k,
    frechet_distance,
    frechet_from_stats,
    matching_score,
    multimodality,
    r_precision,
    text_diversity,
)
from core.skeleton import SMPL24


def _exact_samples(rng, n, mean, cov):
    """Samples whose sample mean and (ddof 1) covariance are exactly ``mean`` and ``cov``."""
    d = len(mean)
    x = rng.normal(size=(n, d))
    x -= x.mean(axis=0)
    w, v = eigh(np.cov(x, rowvar=False))
    x = x @ v @ np.diag(w ** -0.5) @ v.T           # now exactly white
    return x @ np.linalg.cholesky(cov).T + mean


def _closed_form(mu_a, s_a, mu_b, s_b):
    w, v = eigh(s_a)
    root_a = v @ np.diag(np.sqrt(w)) @ v.T
    inner = eigh(root_a @ s_b @ root_a, eigvals_only=True)
    trace_root = np.sqrt(np.clip(inner, 0, None)).sum()
    return float(np.sum((mu_a - mu_b) ** 2) + np.trace(s_a) + np.trace(s_b) - 2 * trace_root)


def test_diagonal_gaussians_by_hand():
    d = frechet_from_stats([0, 0], np.diag([1.0, 4.0]), [1, 2], np.diag([4.0, 9.0]))
    assert d == pytest.approx(5 + (1 - 2) ** 2 + (2 - 3) ** 2)


def test_sample_sets_with_known_moments_match_the_closed_form():
    rng = np.random.default_rng(0)
    a_ = rng.normal(size=(4, 4))
    b_ = rng.normal(size=(4, 4))
    s_a, s_b = a_ @ a_.T + 0.5 * np.eye(4), b_ @ b_.T + 0.5 * np.eye(4)
    mu_a, mu_b = np.array([0.0, 1, 2, 3]), np.array([1.0, -1, 0, 0.5])
    a = _exact_samples(rng, 200, mu_a, s_a)
    b = _exact_samples(rng, 300, mu_b, s_b)
    expected = _closed_form(mu_a, s_a, mu_b, s_b)
    assert frechet_distance(a, b, normalize=False) == pytest.approx(expected, rel=1e-8)


def test_identical_sets_are_at_zero():
    rng = np.random.default_rng(1)
    a = rng.normal(size=(100, 6))
    assert frechet_distance(a, a) == pytest.approx(0.0, abs=1e-6)
    assert frechet_distance(a, a, normalize=False) == pytest.approx(0.0, abs=1e-6)


def test_normalisation_uses_the_reference_sets_statistics():
    rng = np.random.default_rng(2)
    gen = rng.normal(size=(80, 3)) * [1, 10, 100] + 5
    ref = rng.normal(size=(90, 3)) * [2, 5, 50]
    mean, std = ref.mean(axis=0), ref.std(axis=0)
    manual = frechet_distance((gen - mean) / std, (ref - mean) / std, normalize=False)
    assert frechet_distance(gen, ref) == pytest.approx(manual, rel=1e-6)
    # ... so a common per-dimension rescaling of both sets changes nothing.
    assert frechet_distance(gen * [3, 0.1, 7], ref * [3, 0.1, 7]) == pytest.approx(manual, rel=1e-6)


def test_fid_on_motions_is_zero_for_the_same_set_and_positive_otherwise():
    rng = np.random.default_rng(3)
    ref = [still(20) + rng.normal(scale=0.02, size=(20, 24, 3)) for _ in range(4)]
    gen = [still(20) + rng.normal(scale=0.05, size=(20, 24, 3)) for _ in range(4)]
    assert fid_k(ref, ref) == pytest.approx(0.0, abs=1e-4)
    assert fid_k(gen, ref) > 1.0
    assert fid_g(ref, ref, SMPL24) == pytest.approx(0.0, abs=1e-4)


def test_fid_input_errors():
    with pytest.raises(MetricError, match="feature sizes differ"):
        frechet_distance(np.zeros((5, 3)), np.zeros((5, 4)))
    with pytest.raises(MetricError, match="at least 2"):
        fid_k([still(10)], [still(10), still(10)])
    with pytest.raises(MetricError, match="on_complex"):
        frechet_from_stats([0], [[1]], [0], [[1]], on_complex="ignore")


def test_diversity_is_the_mean_pairwise_distance():
    assert diversity([[0.0], [3.0], [4.0]]) == pytest.approx((3 + 4 + 1) / 3)
    # Normalised by a reference with std 2 and mean 1: distances halve.
    assert diversity([[0.0], [3.0], [4.0]], reference=[[-1.0], [3.0]]) == pytest.approx(8 / 3 / 2)
    rng = np.random.default_rng(4)
    motions = [still(10) + rng.normal(scale=0.02, size=(10, 24, 3)) for _ in range(3)]
    assert div_k(motions) > 0


def test_multimodality_all_pairs_and_random_pairs():
    assert multimodality([np.array([[0.0], [2.0]]), np.array([[0.0], [4.0]])], n_pairs=None) == pytest.approx(3.0)
    simplex = np.eye(50) * 3.0  # 50 samples, every pair 3 * sqrt(2) apart
    exact = multimodality([simplex], n_pairs=None)
    assert exact == pytest.approx(3.0 * np.sqrt(2))
    sampled = multimodality([simplex, simplex], n_pairs=10, rng=7)
    assert sampled == multimodality([simplex, simplex], n_pairs=10, rng=7)  # seeded
    assert 0.0 <= sampled <= exact + 1e-12
    assert multimodality([np.ones((50, 4))], n_pairs=10) == 0.0
    with pytest.raises(MetricError, match="random pairs"):
        multimodality([np.eye(5)], n_pairs=10)


def test_r_precision_and_matching_score_on_constructed_embeddings():
    motion = (np.arange(32) * 10.0)[:, None]
    text = motion + 6.0  # each text is nearer the next motion (4) than its own (6), except the last
    r = r_precision(motion, text)
    assert r[1] == pytest.approx(1 / 32)
    assert r[2] == pytest.approx(1.0) and r[3] == pytest.approx(1.0)
    assert matching_score(motion, text) == pytest.approx(6.0)
    assert r_precision(motion, motion)[1] == 1.0
    # An incomplete last batch is dropped, as the HumanML3D evaluator's loader does.
    padded_m = np.vstack([motion, np.zeros((8, 1))])
    padded_t = np.vstack([text, np.full((8, 1), 1e3)])
    assert r_precision(padded_m, padded_t) == r
    with pytest.raises(MetricError, match="full batch"):
        r_precision(motion[:10], text[:10])


def test_text_diversity():
    assert text_diversity(np.ones((301, 8))) == 0.0
    rng = np.random.default_rng(5)
    e = rng.normal(size=(400, 8))
    assert text_diversity(e, rng=1) == text_diversity(e, rng=1)
    assert text_diversity(e) == pytest.approx(diversity(e), rel=0.15)
    with pytest.raises(MetricError, match="more than 300"):
        text_diversity(np.ones((300, 8)))
