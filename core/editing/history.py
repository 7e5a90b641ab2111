"""The variations a user generated: one :class:`HistoryEntry` type for the editor and for project files."""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

HISTORY_LIMIT = 50      # variations kept (each holds a whole motion)


@dataclass(eq=False)
class HistoryEntry:
    """One generated variation: its motion, the request settings that made it and when.

    ``note`` is what the variation is ("Generate (seed 3)"), shown in the *Restore variation* menu and kept
    in the project file; ``seed`` and ``ms_per_step`` are the run's, for the menu and the metrics."""

    motion: np.ndarray | None = field(repr=False)
    settings: dict
    timestamp: float = field(default_factory=time.time)   # seconds since the epoch
    note: str = ""
    seed: int = 0
    ms_per_step: float = 0.0

    @property
    def label(self) -> str:
        return self.note or "variation"


def bounded(entries) -> list[HistoryEntry]:
    """The newest :data:`HISTORY_LIMIT` entries, oldest first."""
    return list(entries)[-HISTORY_LIMIT:]
