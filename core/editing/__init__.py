"""The editor's Qt-free model: pins (one :class:`Pin` type, shared with project files), generation settings,
the rig the shown motion is played on, and the frames a pin edit touches.

Names are imported lazily: ``core.io.project`` reads pins without paying for torch, which only the settings'
sampler names need.
"""
from __future__ import annotations

from core.lazy import lazy_exports

_EXPORTS = {
    "pins": ("Pin", "Pins", "PIN_KINDS", "JOINT_GROUPS", "changed_frames"),
    "settings": ("GenerationSettings", "SAMPLERS", "ENFORCEMENTS", "styles_of"),
}
__getattr__, __dir__, __all__ = lazy_exports(__name__, _EXPORTS)
