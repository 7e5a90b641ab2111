"""Reading and writing MoFusion files: checkpoints, BVH / NPZ / video exports, and the atomic and bounded
readers and writers they share (project files and autosaves are :mod:`core.project`, a layer above).

Names are imported lazily: reading a motion file must not pay for importing torch and safetensors, which
only checkpoints need.
"""
from __future__ import annotations

from core.lazy import lazy_exports

_EXPORTS = {
    "atomic": ("atomic_write", "atomic_write_bytes", "atomic_write_text", "atomic_write_with", "atomic_write_many",
               "WriteError"),
    "checkpoint": ("CheckpointError", "save_checkpoint", "load_checkpoint", "load_checkpoint_config",
                   "load_state_strict", "validate_config"),
    "bvh_export": ("BvhExport", "BvhExportError", "positions_to_bvh"),
    "npz": ("MotionFileError", "save_motion_npz", "load_motion_npz"),
    "video": ("VideoError", "write_video", "probe_video"),
}
__getattr__, __dir__, __all__ = lazy_exports(__name__, _EXPORTS)
