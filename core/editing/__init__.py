"""The editor's Qt-free model: pins (one :class:`Pin` type, shared with project files), generation settings,
the evented :class:`EditorModel` that views subscribe to (what they show of it: ``display``, the live input's
:class:`LiveStatus`), its undo commands and stack, and the variations' :class:`HistoryEntry` (also the project
file's).

Names are imported lazily: ``core.project`` (the project files) reads pins and history without paying for torch, which only
the settings' sampler names need.
"""
from __future__ import annotations

from core.lazy import lazy_exports

_EXPORTS = {
    "pins": ("Pin", "Pins", "PIN_KINDS", "JOINT_GROUPS", "changed_frames"),
    "settings": ("GenerationSettings", "SAMPLERS", "ENFORCEMENTS"),
    "events": ("Event",),
    "history": ("HistoryEntry", "HISTORY_LIMIT"),
    "undo": ("UndoCommand", "UndoStack"),
    "model": ("EditorModel", "MotionState", "AudioData", "CheckpointInfo", "Progress"),
    "commands": ("MotionCommand", "PinsCommand", "TempoCommand"),
    "tempo": ("Tempo", "TempoCorrection", "TempoError", "TapTempo", "corrected_beats"),
    "song": ("SongStatus",),
    "live_status": ("LiveStatus",),
    "display": ("Overlays", "DIAGNOSTICS"),
}
__getattr__, __dir__, __all__ = lazy_exports(__name__, _EXPORTS)
