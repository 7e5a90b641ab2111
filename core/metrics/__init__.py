"""Reproducible evaluation metrics; each function's docstring cites the definition it follows and its units.

Motion inputs are world joint positions ``(N, J, 3)`` in metres, Y up, with a :class:`core.skeleton.Skeleton`
and a frame rate (30 fps by default). Bad input raises :class:`MetricError` (a ``ValueError``).

- :mod:`.beat_alignment`: Beat Alignment Score in both public definitions (FACT and Bailando).
- :mod:`.kinetic`, :mod:`.geometric`: the AIST++ kinetic (72-d) and manual/geometric (32-d) features.
- :mod:`.fid`: Frechet distance, FID_k and FID_g.
- :mod:`.diversity`: Div_k/Div_g, multimodality, R-precision, matching score, text diversity.
- :mod:`.physical`: EDGE's PFC, foot skating ratio, bone-length consistency, left/right symmetry.
- :mod:`.editing`: in-betweening and forecasting errors, their baselines, seam velocity.
- :mod:`.attention`: cross-attention mass near music beats.
- :mod:`.checks`: the input checks they share, and :class:`MetricError`.
"""
from __future__ import annotations

from core.metrics.attention import AttentionBeatMass, attention_beat_mass, attention_on_beat_curve
from core.metrics.beat_alignment import (
    PAPER_SIGMA_FRAMES,
    bas_bailando,
    bas_fact,
    motion_beat_frames,
    motion_beats,
)
from core.metrics.checks import MetricError
from core.metrics.diversity import (
    div_g,
    div_k,
    diversity,
    matching_score,
    multimodality,
    r_precision,
    text_diversity,
)
from core.metrics.editing import (
    SeamVelocity,
    forecast_error,
    inbetween_error,
    linear_interpolation,
    mpjpe,
    seam_velocity,
    zero_velocity,
)
from core.metrics.fid import fid_g, fid_k, frechet_distance, frechet_from_stats
from core.metrics.geometric import geometric_features, to_smpl24
from core.metrics.kinetic import kinetic_features
from core.metrics.physical import (
    bone_length_consistency,
    foot_skating_ratio,
    pfc,
    symmetry_error,
)

__all__ = [
    "MetricError",
    "PAPER_SIGMA_FRAMES",
    "bas_fact", "bas_bailando", "motion_beats", "motion_beat_frames",
    "kinetic_features", "geometric_features", "to_smpl24",
    "frechet_distance", "frechet_from_stats", "fid_k", "fid_g",
    "diversity", "div_k", "div_g", "multimodality", "r_precision", "matching_score", "text_diversity",
    "pfc", "foot_skating_ratio", "bone_length_consistency", "symmetry_error",
    "mpjpe", "inbetween_error", "forecast_error", "linear_interpolation", "zero_velocity",
    "seam_velocity", "SeamVelocity",
    "attention_beat_mass", "attention_on_beat_curve", "AttentionBeatMass",
]
