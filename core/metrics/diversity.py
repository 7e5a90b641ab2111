"""Diversity, multimodality and the text-to-motion retrieval metrics, on given feature vectors / embeddings.

- :func:`diversity` (Div_k / Div_g): Bailando ``utils/metrics_new.py`` ``calculate_avg_distance``: the mean
  Euclidean distance over all unordered pairs of the set's feature vectors; in ``quantized_metrics`` the
  features are first z-scored by the ground-truth set (pass ``reference=``). :func:`div_k`/:func:`div_g`
  compute it on motions.
- :func:`multimodality`: MoFusion Sec. 4 (K = 50 samples per music input) after Guo et al. 2020/2022 and MDM:
  for each input, the mean distance between random pairs of its own samples, averaged over inputs. Random
  pairs follow the text-to-motion evaluator (``calculate_multimodality`` of Guo et al., as copied into MDM,
  ``GuyTevet/motion-diffusion-model: data_loaders/humanml/utils/metrics.py``): ``n_pairs`` first and ``n_pairs``
  second indices drawn without replacement, paired in order; ``n_pairs=None`` uses every unordered pair.
- :func:`r_precision` and :func:`matching_score`: the HumanML3D protocol (Guo et al. CVPR 2022,
  ``calculate_R_precision``/``calculate_top_k``; evaluation batches of 32 with ``drop_last``): in each batch
  of 32 (text, motion) pairs, a text is a hit at k when its own motion is among its k nearest motions
  (Euclidean); R-precision@k is the hit fraction over all batches. The matching score is the mean distance
  between each text and its own motion.
- :func:`text_diversity`: Guo et al. ``calculate_diversity``: mean distance between ``n_pairs = 300`` random
  pairs of generated-motion embeddings.

The embeddings come from the text-to-motion evaluator networks, which this project does not ship: these
functions take the embeddings as given. Units are those of the features.
"""
from __future__ import annotations

import numpy as np

from core.metrics.checks import MetricError, feature_matrix
from core.metrics.fid import normalize_by_reference
from core.metrics.geometric import REFERENCE_TIME_PER_FRAME, geometric_features
from core.metrics.kinetic import kinetic_features

HUMANML3D_BATCH = 32     # the evaluator's batch size for R-precision
T2M_DIVERSITY_PAIRS = 300
T2M_MULTIMODALITY_PAIRS = 10


def _rng(rng) -> np.random.Generator:
    return rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)


def _mean_pairwise_distance(f: np.ndarray) -> float:
    n = f.shape[0]
    d = np.linalg.norm(f[:, None, :] - f[None, :, :], axis=-1)
    return float(d[np.triu_indices(n, k=1)].mean())


def diversity(feats, reference=None) -> float:
    """Mean Euclidean distance over all unordered pairs of ``feats (N, D)`` (Bailando Div_k/Div_g).

    With ``reference (M, D)``, the features are first z-scored by the reference set's mean/std, as Bailando's
    ``quantized_metrics`` does for Div_k/Div_g of generated motions.
    """
    f = feature_matrix(feats, min_rows=2)
    if reference is not None:
        f, _ = normalize_by_reference(f, reference)
    return _mean_pairwise_distance(f)


def div_k(motions, fps: float = 30.0, reference=None) -> float:
    """Div_k of a list of motions ``(N, J, 3)``; ``reference``: reference motions for the normalisation."""
    f = np.stack([kinetic_features(m, fps) for m in motions])
    ref = None if reference is None else np.stack([kinetic_features(m, fps) for m in reference])
    return diversity(f, ref)


def div_g(motions, skeleton, reference=None, time_per_frame: float = REFERENCE_TIME_PER_FRAME) -> float:
    """Div_g of a list of motions on ``skeleton``; ``reference``: reference motions for the normalisation."""
    f = np.stack([geometric_features(m, skeleton, time_per_frame) for m in motions])
    ref = None if reference is None else np.stack([geometric_features(m, skeleton, time_per_frame)
                                                   for m in reference])
    return diversity(f, ref)


def multimodality(feats_per_input, n_pairs: int | None = T2M_MULTIMODALITY_PAIRS, rng=0) -> float:
    """Mean distance between pairs of samples generated for the same input, averaged over inputs.

    ``feats_per_input``: a list with one ``(K, D)`` array per input (K samples, e.g. 50). ``n_pairs``: random
    pairs per input (needs ``K >= n_pairs``), or ``None`` for all unordered pairs (deterministic). ``rng``: a
    seed or ``numpy.random.Generator``.
    """
    groups = [feature_matrix(g, "samples of one input", min_rows=2) for g in feats_per_input]
    if not groups:
        raise MetricError("multimodality needs at least one input with its samples")
    if len({g.shape[1] for g in groups}) != 1:
        raise MetricError("all inputs' samples must have the same feature size")
    if n_pairs is None:
        return float(np.mean([_mean_pairwise_distance(g) for g in groups]))
    n_pairs = int(n_pairs)
    gen = _rng(rng)
    dists = []
    for g in groups:
        if g.shape[0] < n_pairs:
            raise MetricError(f"an input has {g.shape[0]} samples but {n_pairs} random pairs were asked for")
        first = gen.choice(g.shape[0], n_pairs, replace=False)
        second = gen.choice(g.shape[0], n_pairs, replace=False)
        dists.append(np.linalg.norm(g[first] - g[second], axis=1))
    return float(np.mean(np.concatenate(dists)))


def _paired(motion_emb, text_emb) -> tuple[np.ndarray, np.ndarray]:
    m = feature_matrix(motion_emb, "motion embeddings")
    t = feature_matrix(text_emb, "text embeddings")
    if m.shape != t.shape:
        raise MetricError(f"motion and text embeddings must pair up one to one: {m.shape} vs {t.shape}")
    return m, t


def _distances(t: np.ndarray, m: np.ndarray) -> np.ndarray:
    """Euclidean distance matrix, rows texts and columns motions (``euclidean_distance_matrix``)."""
    d2 = (t * t).sum(1)[:, None] - 2.0 * t @ m.T + (m * m).sum(1)[None, :]
    return np.sqrt(np.maximum(d2, 0.0))


def r_precision(motion_emb, text_emb, top_k=(1, 2, 3), batch_size: int = HUMANML3D_BATCH) -> dict[int, float]:
    """R-precision@k (HumanML3D protocol) of paired ``(N, D)`` embeddings; row i of each is one pair.

    Pairs are taken in order in batches of ``batch_size`` (32); an incomplete last batch is dropped, as the
    evaluator's data loader does. Returns ``{k: fraction of texts whose motion ranks in their top k}``.
    """
    m, t = _paired(motion_emb, text_emb)
    ks = tuple(int(k) for k in top_k)
    if not ks or min(ks) < 1 or max(ks) > batch_size:
        raise MetricError(f"top_k values must lie in 1..{batch_size}, got {top_k}")
    n_batches = m.shape[0] // batch_size
    if n_batches == 0:
        raise MetricError(f"R-precision needs at least one full batch of {batch_size} pairs, got {m.shape[0]}")
    hits = np.zeros(len(ks))
    for b in range(n_batches):
        sl = slice(b * batch_size, (b + 1) * batch_size)
        order = np.argsort(_distances(t[sl], m[sl]), axis=1, kind="stable")
        rank = np.argmax(order == np.arange(batch_size)[:, None], axis=1)  # 0 = own motion is nearest
        hits += [(rank < k).sum() for k in ks]
    return {k: float(h / (n_batches * batch_size)) for k, h in zip(ks, hits, strict=True)}


def matching_score(motion_emb, text_emb, batch_size: int = HUMANML3D_BATCH) -> float:
    """Mean Euclidean distance between each text embedding and its own motion's (same batches as R-precision)."""
    m, t = _paired(motion_emb, text_emb)
    n = (m.shape[0] // batch_size) * batch_size
    if n == 0:
        raise MetricError(f"the matching score needs at least one full batch of {batch_size} pairs")
    return float(np.linalg.norm(t[:n] - m[:n], axis=1).mean())


def text_diversity(motion_emb, n_pairs: int = T2M_DIVERSITY_PAIRS, rng=0) -> float:
    """Diversity of generated-motion embeddings (Guo et al. ``calculate_diversity``): mean distance of
    ``n_pairs`` random pairs (first and second indices drawn without replacement); needs N > n_pairs."""
    f = feature_matrix(motion_emb, "motion embeddings")
    if f.shape[0] <= n_pairs:
        raise MetricError(f"text diversity draws {n_pairs} pairs and needs more than {n_pairs} samples, "
                          f"got {f.shape[0]}")
    gen = _rng(rng)
    first = gen.choice(f.shape[0], n_pairs, replace=False)
    second = gen.choice(f.shape[0], n_pairs, replace=False)
    return float(np.linalg.norm(f[first] - f[second], axis=1).mean())
