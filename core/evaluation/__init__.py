"""Reproducible evaluation: the metric suite behind ``mofusion eval`` and its report (Markdown, PNG, JSON).

Names are imported lazily: ``mofusion --help`` registers the ``eval`` subcommand (``core.evaluation.cli``)
and must not pay for the suite and its metrics.
"""
from __future__ import annotations

from core.lazy import lazy_exports

_EXPORTS = {
    "report": ("write_report",),
    "suite": ("FAMILIES", "EvalItem", "EvalSettings", "EvaluationError", "evaluate_checkpoint", "evaluate_folder",
              "keyframe_frames", "load_items", "quality_checks", "shuffle_music"),
}
__getattr__, __dir__, __all__ = lazy_exports(__name__, _EXPORTS)
