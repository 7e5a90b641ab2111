"""Reproducible evaluation: the metric suite behind ``mofusion eval`` and its report (Markdown, PNG, JSON).

Names are imported lazily: ``mofusion --help`` registers the ``eval`` subcommand (``core.evaluation.cli``)
and must not pay for the suite and its metrics.
"""
from __future__ import annotations

import importlib

_EXPORTS = {
    "report": ("write_report",),
    "suite": ("FAMILIES", "EvalItem", "EvalSettings", "EvaluationError", "evaluate_checkpoint", "evaluate_folder",
              "keyframe_frames", "load_items", "quality_checks", "shuffle_music"),
}
_WHERE = {name: module for module, names in _EXPORTS.items() for name in names}
__all__ = sorted(_WHERE)


def __getattr__(name: str):
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'core.evaluation' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"core.evaluation.{module}"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
