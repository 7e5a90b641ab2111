"""Reproducible evaluation: the metric suite behind ``mofusion eval`` and its report (Markdown, PNG, JSON).

Names are imported lazily: ``mofusion --help`` registers the ``eval`` subcommand (``core.evaluation.cli``)
and must not pay for the suite and its metrics.
"""
from __future__ import annotations

from core.lazy import lazy_exports

_EXPORTS = {
    "checks": ("quality_checks",),
    "errors": ("EvaluationError",),
    "item_sources": ("load_items",),
    "items": ("EvalItem",),
    "metric_families": ("FAMILIES", "keyframe_frames"),
    "music_shuffle": ("shuffle_music",),
    "report": ("write_report",),
    "settings": ("EvalSettings",),
    "suite": ("evaluate_checkpoint", "evaluate_folder"),
}
__getattr__, __dir__, __all__ = lazy_exports(__name__, _EXPORTS)
