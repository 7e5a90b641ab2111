"""Dragging a joint in the 3D view: which joint a press lands on, where the pointer is in the world at that
joint's depth, and the event filter that turns a press-move-release into ``joint_dragged``."""
from __future__ import annotations

import math

import numpy as np
from PySide6.QtCore import QEvent, QObject, Qt

PICK_PIXELS = 14           # a press this close to a joint drags it


def _pixels(plotter, x: float, y: float) -> tuple[float, float]:
    """Widget coordinates -> VTK display coordinates (pixels, origin bottom left)."""
    ratio = plotter.interactor.devicePixelRatioF()
    h = plotter.ren_win.GetSize()[1]
    return x * ratio, h - 1.0 - y * ratio


def joint_at(plotter, pose: np.ndarray, x: float, y: float) -> tuple[int, float] | None:
    """The joint of ``pose`` drawn within :data:`PICK_PIXELS` of widget point ``(x, y)``, and its depth."""
    ren = plotter.renderer
    px, py = _pixels(plotter, x, y)
    best = None
    for j, p in enumerate(pose):
        ren.SetWorldPoint(float(p[0]), float(p[1]), float(p[2]), 1.0)
        ren.WorldToDisplay()
        dx, dy, dz = ren.GetDisplayPoint()
        d = math.hypot(dx - px, dy - py)
        if d <= PICK_PIXELS * plotter.interactor.devicePixelRatioF() and (best is None or d < best[0]):
            best = (d, j, dz)
    return None if best is None else (best[1], best[2])


def world_at(plotter, x: float, y: float, depth: float) -> np.ndarray:
    """The world point under widget point ``(x, y)`` at display ``depth``."""
    ren = plotter.renderer
    px, py = _pixels(plotter, x, y)
    ren.SetDisplayPoint(px, py, depth)
    ren.DisplayToWorld()
    wx, wy, wz, ww = ren.GetWorldPoint()
    return np.array([wx, wy, wz]) / (ww if abs(ww) > 1e-12 else 1.0)


class JointDrag(QObject):
    """Mouse events on the 3D view: a press on a joint drags it (in the plane facing the camera) instead
    of orbiting; the release reports the joint and its new world position."""

    def __init__(self, view):
        super().__init__(view)
        self.view = view
        self.joint: int | None = None
        self.depth = 0.0

    def eventFilter(self, obj, ev) -> bool:  # noqa: N802 (Qt naming)
        v = self.view
        t = ev.type()
        if t == QEvent.Type.MouseButtonPress and ev.button() == Qt.MouseButton.LeftButton and v.drag_enabled:
            hit = v.joint_at(ev.position().x(), ev.position().y())
            if hit is not None:
                self.joint, self.depth = hit
                return True
        elif t == QEvent.Type.MouseMove and self.joint is not None:
            v.show_dragged(self.joint, v.world_at(ev.position().x(), ev.position().y(), self.depth))
            return True
        elif t == QEvent.Type.MouseButtonRelease and self.joint is not None:
            joint, self.joint = self.joint, None
            v.joint_dragged.emit(joint, v.world_at(ev.position().x(), ev.position().y(), self.depth))
            return True
        return False
