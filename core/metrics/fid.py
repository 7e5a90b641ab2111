"""Frechet distance between feature sets, and FID_k / FID_g on motions.

The Frechet distance of two Gaussians (Dowson & Landau 1982; FID of Heusel et al. 2017)::

    d^2 = |mu_a - mu_b|^2 + tr(S_a + S_b - 2 (S_a S_b)^(1/2))

with the sample means and covariances (``np.cov(rowvar=False)``, ddof 1). The matrix square root is
``scipy.linalg.sqrtm``; when it is not finite, ``eps = 1e-5`` is added to both diagonals (Bailando's
``calc_fid``), and a complex result is checked: imaginary parts on the diagonal above ``1e-3`` raise
(``on_complex="raise"``, as in pytorch-fid) or are dropped (``on_complex="real"``, as Bailando does with the
raise commented out). The real part is used otherwise.

Normalisation: FACT's paper computes FID on raw kinetic/manual features; the FID_k/FID_g numbers published
since Bailando (CVPR 2022), and the MoFusion paper's comparison table with them, come from Bailando's
``utils/metrics_new.py`` ``quantized_metrics``, which first z-scores **both** sets by the **reference
(ground-truth) set's** per-dimension mean and standard deviation (``(f - mean) / (std + 1e-10)``, population
std). ``frechet_distance(..., normalize=True)`` (the default) follows Bailando; ``normalize=False`` is FACT.
"""
from __future__ import annotations

import warnings

import numpy as np
from scipy import linalg

from core.metrics.checks import MetricError, feature_matrix
from core.metrics.geometric import REFERENCE_TIME_PER_FRAME, geometric_features
from core.metrics.kinetic import kinetic_features

NORMALIZE_EPS = 1e-10  # Bailando normalize(): (feat - mean) / (std + 1e-10)
SQRTM_EPS = 1e-5       # Bailando calc_fid(): offset added when sqrtm is not finite
IMAG_ATOL = 1e-3       # pytorch-fid / Bailando: tolerance on the diagonal's imaginary part


def normalize_by_reference(feats, reference) -> tuple[np.ndarray, np.ndarray]:
    """Z-score ``feats`` and ``reference`` by the reference's mean and population std (Bailando ``normalize``)."""
    f = feature_matrix(feats, "generated features")
    r = feature_matrix(reference, "reference features")
    if f.shape[1] != r.shape[1]:
        raise MetricError(f"feature sizes differ: {f.shape[1]} generated vs {r.shape[1]} reference dims")
    mean, std = r.mean(axis=0), r.std(axis=0)
    return (f - mean) / (std + NORMALIZE_EPS), (r - mean) / (std + NORMALIZE_EPS)


def _sqrtm(a: np.ndarray) -> np.ndarray:
    with warnings.catch_warnings():
        # A singular product (fewer samples than dims) makes scipy warn; finiteness is checked by the caller.
        warnings.simplefilter("ignore", linalg.LinAlgWarning)
        return linalg.sqrtm(a)


def frechet_from_stats(mu_a, sigma_a, mu_b, sigma_b, on_complex: str = "raise") -> float:
    """Frechet distance between N(mu_a, sigma_a) and N(mu_b, sigma_b) (squared units of the features)."""
    if on_complex not in ("raise", "real"):
        raise MetricError(f"on_complex must be 'raise' or 'real', got {on_complex!r}")
    mu_a, mu_b = np.atleast_1d(np.asarray(mu_a, float)), np.atleast_1d(np.asarray(mu_b, float))
    s_a, s_b = np.atleast_2d(np.asarray(sigma_a, float)), np.atleast_2d(np.asarray(sigma_b, float))
    if mu_a.shape != mu_b.shape or s_a.shape != s_b.shape or s_a.shape != (mu_a.size, mu_a.size):
        raise MetricError(f"Gaussian statistics do not match: means {mu_a.shape} / {mu_b.shape}, "
                          f"covariances {s_a.shape} / {s_b.shape}")
    diff = mu_a - mu_b
    covmean = _sqrtm(s_a @ s_b)
    if not np.isfinite(covmean).all():
        offset = np.eye(s_a.shape[0]) * SQRTM_EPS
        covmean = _sqrtm((s_a + offset) @ (s_b + offset))
    if np.iscomplexobj(covmean):
        if on_complex == "raise" and not np.allclose(np.diagonal(covmean).imag, 0, atol=IMAG_ATOL):
            raise MetricError(f"the Frechet distance's matrix square root has an imaginary component of "
                              f"{np.max(np.abs(covmean.imag)):.3g}; use more samples or on_complex='real'")
        covmean = covmean.real
    return float(diff @ diff + np.trace(s_a) + np.trace(s_b) - 2.0 * np.trace(covmean))


def frechet_distance(feats_a, feats_b, normalize: bool = True, on_complex: str = "real") -> float:
    """Frechet distance between generated ``feats_a (Na, D)`` and reference ``feats_b (Nb, D)``.

    ``normalize=True`` z-scores both by the reference set (Bailando ``quantized_metrics``; unitless);
    ``normalize=False`` uses the raw features (FACT; squared feature units). ``on_complex`` defaults to
    Bailando's "real" so that published numbers reproduce; pass "raise" for the strict check.
    """
    a = feature_matrix(feats_a, "generated features", min_rows=2)
    b = feature_matrix(feats_b, "reference features", min_rows=2)
    if a.shape[1] != b.shape[1]:
        raise MetricError(f"feature sizes differ: {a.shape[1]} generated vs {b.shape[1]} reference dims")
    if normalize:
        a, b = normalize_by_reference(a, b)
    return frechet_from_stats(a.mean(axis=0), np.atleast_2d(np.cov(a, rowvar=False)),
                              b.mean(axis=0), np.atleast_2d(np.cov(b, rowvar=False)), on_complex=on_complex)


def _stack(motions, extract, name: str) -> np.ndarray:
    motions = list(motions)
    if len(motions) < 2:
        raise MetricError(f"FID needs at least 2 {name} motions, got {len(motions)}")
    return np.stack([extract(m) for m in motions])


def fid_k(gen_list, ref_list, fps: float = 30.0, normalize: bool = True, on_complex: str = "real") -> float:
    """FID_k: Frechet distance of kinetic features (:func:`core.metrics.kinetic.kinetic_features`).

    ``gen_list``/``ref_list``: motions ``(N, J, 3)`` (m, Y up) on the same skeleton, ``fps`` frames/s.
    """
    gen = _stack(gen_list, lambda m: kinetic_features(m, fps), "generated")
    ref = _stack(ref_list, lambda m: kinetic_features(m, fps), "reference")
    return frechet_distance(gen, ref, normalize=normalize, on_complex=on_complex)


def fid_g(gen_list, ref_list, skeleton, time_per_frame: float = REFERENCE_TIME_PER_FRAME, normalize: bool = True,
          on_complex: str = "real") -> float:
    """FID_g: Frechet distance of geometric features (:func:`core.metrics.geometric.geometric_features`).

    Motions ``(N, J, 3)`` on ``skeleton`` (SMPL22 or SMPL24); ``time_per_frame`` as in the geometric features.
    """
    gen = _stack(gen_list, lambda m: geometric_features(m, skeleton, time_per_frame), "generated")
    ref = _stack(ref_list, lambda m: geometric_features(m, skeleton, time_per_frame), "reference")
    return frechet_distance(gen, ref, normalize=normalize, on_complex=on_complex)
