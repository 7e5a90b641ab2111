"""The editor's Qt-free model: pins (one :class:`Pin` type, shared with project files), generation settings,
the rig the shown motion is played on, and the frames a pin edit touches.

Names are imported lazily: ``core.io.project`` reads pins without paying for torch, which only the settings'
sampler names need.
"""
from __future__ import annotations

import importlib

_EXPORTS = {
    "pins": ("Pin", "Pins", "PIN_KINDS", "JOINT_GROUPS", "changed_frames"),
    "settings": ("GenerationSettings", "SAMPLERS", "ENFORCEMENTS", "styles_of"),
}
_WHERE = {name: module for module, names in _EXPORTS.items() for name in names}
__all__ = sorted(_WHERE)


def __getattr__(name: str):
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'core.editing' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"core.editing.{module}"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
