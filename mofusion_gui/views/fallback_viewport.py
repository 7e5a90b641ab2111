"""The 3D view's stand-in where OpenGL is missing, and :func:`create_viewport`, which picks one of the two."""
from __future__ import annotations

import contextlib

import numpy as np
from PySide6.QtCore import Qt, Signal
from PySide6.QtWidgets import QLabel, QWidget

from . import colors
from .opengl_probe import opengl_available
from .viewport import ANTI_ALIASING_MODES, CAMERA_PRESETS, SkeletonViewport
from .viewport_watch import ViewportWatch


class FallbackViewport(QLabel):
    """Stands in for :class:`SkeletonViewport` where OpenGL is missing; says why, and meets the same
    :class:`~mofusion_gui.views.viewport_protocol.Viewport`.

    The setters validate nothing beyond remembering the latest values, so an app can drive either view;
    pictures (``screenshot``) are refused with :attr:`reason`.
    """

    can_render = False
    reason = ""                                # set to why, when made
    joint_dragged = Signal(int, object)        # never emitted: nothing can be dragged here

    def __init__(self, reason: str, parent: QWidget | None = None):
        super().__init__(parent)
        self.reason = reason
        self.setAlignment(Qt.AlignmentFlag.AlignCenter)
        self.setWordWrap(True)
        self.setMinimumSize(200, 150)
        self.setStyleSheet(f"background: {colors.BACKGROUND_BOTTOM}; color: {colors.AXIS}; padding: 12px;")
        self.setText(f"3D view unavailable\n\n{reason}")
        self._pose = None
        self._camera_preset = "follow"
        self._anti_aliasing = None
        self.auto_frame = True

    frames_rendered = 0

    def set_auto_frame(self, on: bool) -> None:
        self.auto_frame = bool(on)

    def reframe(self) -> None:
        return None

    @property
    def pose(self):
        return None if self._pose is None else self._pose.copy()

    @property
    def camera_preset(self) -> str:
        return self._camera_preset

    @property
    def anti_aliasing(self) -> str | None:
        return self._anti_aliasing

    def watch(self, model) -> None:
        self._watch = ViewportWatch(self, model)

    def set_skeleton(self, skeleton) -> None:
        self._pose = None

    def set_pose(self, pose) -> None:
        self._pose = np.array(pose, dtype=np.float64, copy=True)

    def set_trail(self, root_xyz) -> None:
        return None

    def set_ghosts(self, poses) -> None:
        return None

    def set_bone_scalars(self, values, label: str = "", clim=None) -> None:
        return None

    def set_floor(self, size: float = 8.0, spacing: float = 0.5, center=(0.0, 0.0)) -> None:
        return None

    def set_camera_preset(self, name: str) -> None:
        if name not in CAMERA_PRESETS:
            raise ValueError(f"unknown camera preset {name!r}; choose one of {', '.join(CAMERA_PRESETS)}")
        self._camera_preset = name

    def set_anti_aliasing(self, mode: str | None) -> None:
        if mode not in ANTI_ALIASING_MODES:
            raise ValueError(f"anti-aliasing must be None or 'fxaa', got {mode!r}")
        self._anti_aliasing = mode

    def camera_state(self) -> None:
        return None

    def set_camera_state(self, state) -> None:
        return None

    def image_size(self) -> tuple[int, int]:
        return (0, 0)

    def rendering_at(self, size):
        return contextlib.nullcontext()

    def screenshot(self) -> np.ndarray:
        raise RuntimeError(f"the 3D view cannot take pictures here: {self.reason}")

    def render(self) -> None:
        return None

    def render_now(self) -> None:
        return None

    def shutdown(self) -> None:
        return None


def create_viewport(parent: QWidget | None = None, **kwargs) -> SkeletonViewport | FallbackViewport:
    """A :class:`SkeletonViewport` where OpenGL works, else a :class:`FallbackViewport` saying why."""
    ok, reason = opengl_available()
    if not ok:
        return FallbackViewport(reason, parent)
    return SkeletonViewport(parent, **kwargs)
