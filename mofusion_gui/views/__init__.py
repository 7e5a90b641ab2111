"""Reusable views of MoFusion Studio. Each takes plain numpy arrays through setters and knows nothing of
the engine or the project files; each follows the editing model by itself (its ``watch(model)``, which the main
window calls), so no controller pushes into it.

- :class:`SkeletonViewport` (3D, pyvista) and its :class:`FallbackViewport`; :func:`create_viewport`
  picks one after :func:`opengl_available` probes the OpenGL context;
- :class:`TimelineView`: waveform, beat grids, keyframes, seed/loop/re-roll regions, playhead;
- :class:`AttentionPanel`: cross-attention heatmap per U-Net level, head and denoising step;
- :class:`MetricsPanel`: named metrics with units and definitions.
"""
from .attention_panel import AttentionError, AttentionPanel
from .fallback_viewport import FallbackViewport, create_viewport
from .metrics_panel import MetricsPanel
from .opengl_probe import opengl_available
from .timeline import TimelineView, WaveformPyramid
from .viewport import SkeletonViewport

__all__ = [
    "AttentionError", "AttentionPanel", "FallbackViewport", "MetricsPanel", "SkeletonViewport",
    "TimelineView", "WaveformPyramid", "create_viewport", "opengl_available",
]
