"""The error of ``mofusion eval``: an evaluation that cannot run as asked."""
from __future__ import annotations


class EvaluationError(ValueError):
    """An evaluation that cannot run as asked (missing data, unusable files, bad settings)."""
