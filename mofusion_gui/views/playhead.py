"""How a 2D view follows the model's clock: :class:`PlayheadFollower`.

While the clock runs (playing, or a video being rendered) the timeline's and the attention panel's playheads and
the status bar's time follow at most every so often: under software OpenGL every repaint of those plots costs as
much as the 3D frame, and the skeleton (drawn at every step of the clock) is what the eye follows. Paused, seeks
and steps show at once.
"""
from __future__ import annotations

import math
import time
from collections.abc import Callable

from PySide6.QtCore import QObject, QTimer

# While the clock runs, the timeline's playhead and the time label follow at most this often.
INDICATOR_MS = 50
# The attention panel's playhead moves less often and in its own repaint (Qt uploads the bounding box of all
# dirty widgets to the compositor in one piece, so repainting it with the timeline costs a whole-window upload).
ATTENTION_PLAYHEAD_MS = 200


class PlayheadFollower(QObject):
    """Calls ``show()`` when ``model``'s playhead (a ``core.editing.EditorModel``) moves or the clock stops: at
    once while it stands still, at most every ``ms`` while it runs. A due update is shown in the same event-loop
    turn as the 3D frame (both reach the screen in one flush), unless ``own_turn``: then, while the clock runs,
    always from its timer, in a repaint of its own."""

    def __init__(self, model, show: Callable[[], None], ms: int, own_turn: bool = False,
                 parent: QObject | None = None):
        super().__init__(parent)
        self._model = model
        self._show = show
        self._ms = int(ms)
        self._own_turn = bool(own_turn)
        self._at = -math.inf
        self._timer = QTimer(self)
        self._timer.setSingleShot(True)
        self._timer.timeout.connect(self.show_now)
        model.playhead_changed.connect(self._moved)
        model.playing_changed.connect(self._moved)        # stopped: where it stopped, at once
        model.rendering_changed.connect(self._moved)
        model.checkpoint_changed.connect(self._moved)     # another frame rate: the same frame, another time

    def _running(self) -> bool:
        return self._model.playing or self._model.rendering is not None

    def _moved(self, *_args) -> None:
        if not self._running():
            self._timer.stop()
            self.show_now()
        elif self._own_turn:
            if not self._timer.isActive():
                self._timer.start(self._ms)
        else:
            wait = self._ms / 1000.0 - (time.monotonic() - self._at)
            if wait <= 0:
                self._timer.stop()
                self.show_now()
            elif not self._timer.isActive():
                self._timer.start(max(1, int(1000.0 * wait)))

    def show_now(self) -> None:
        self._at = time.monotonic()
        self._show()

    def stop(self) -> None:
        self._timer.stop()
