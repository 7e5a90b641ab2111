"""The keyboard back to the editor when one of its dialogs closes.

A window manager hands activation back to the window a dialog belonged to. Without one (Xvfb, some kiosk and
remote sessions) the closed dialog kept the focus: the editor's shortcuts (Ctrl+Return, Space) went nowhere until
a click, and the dialog's pixels stayed where no widget repaints (the strip between the docks).
"""
from __future__ import annotations

from PySide6.QtCore import QObject, QTimer
from PySide6.QtGui import QGuiApplication
from PySide6.QtWidgets import QApplication, QWidget

WATCHED = "mofusion_dialog_focus"      # marks a dialog's window already watched


class DialogFocus(QObject):
    """Watches the application's focus window for ``window`` (a top-level widget)."""

    def __init__(self, window: QWidget):
        super().__init__(window)
        self._window = window
        QGuiApplication.instance().focusWindowChanged.connect(self._changed)

    def _changed(self, now) -> None:
        """A dialog of the window took the focus: watch it hide (no focus change is signalled when it closes)."""
        handle = self._window.windowHandle()
        if now is None or handle is None or now is handle or now.transientParent() is not handle:
            return
        if not now.property(WATCHED):
            now.setProperty(WATCHED, True)
            now.visibleChanged.connect(self._visible)

    def _visible(self, visible: bool) -> None:
        if not visible:
            QTimer.singleShot(0, self._give_back)

    def _give_back(self) -> None:
        w = self._window
        focus = QGuiApplication.focusWindow()
        if not w.isVisible() or QApplication.activeModalWidget() is not None or (focus is not None and focus.isVisible()):
            return                      # another window has it, or another dialog is open
        w.raise_()
        w.activateWindow()
        w.update()
