"""The status bar's permanent indicators: sampling progress and speed, the playhead's time, playing or not."""
from __future__ import annotations

from PySide6.QtWidgets import QLabel, QProgressBar, QStatusBar

from .playhead import INDICATOR_MS, PlayheadFollower


class StatusIndicators:
    """The widgets a status bar shows at its right; they follow the model (:meth:`watch`), the window owns the
    bar."""

    def __init__(self, bar: QStatusBar):
        self.progress = QProgressBar()
        self.progress.setMaximumWidth(160)
        self.progress.setTextVisible(True)
        self.progress.setFormat("step %v / %m")
        self.progress.hide()
        self.speed_label = QLabel("")
        self.time_label = QLabel("0:00.00")
        # a fixed width: a label that changes size with every frame re-lays out (and repaints) the window
        self.time_label.setFixedWidth(self.time_label.fontMetrics().horizontalAdvance("00:00.00  frame 00000") + 8)
        self.play_label = QLabel("")
        for w in (self.play_label, self.speed_label, self.progress, self.time_label):
            bar.addPermanentWidget(w)

    def watch(self, model) -> None:
        """Follow ``model`` (a ``core.editing.EditorModel``): the sampling run's progress, playing or not (and
        whether it is heard), and the playhead's time (at most every ``INDICATOR_MS`` while the clock runs)."""
        model.progress_changed.connect(lambda: self.show_progress(model.progress))
        model.playing_changed.connect(lambda _playing: self.set_playing(model.playing, model.audible))
        self._playhead_follower = PlayheadFollower(
            model, lambda: self.set_time(model.current_time, model.current_frame), INDICATOR_MS,
            parent=self.time_label)

    def show_progress(self, progress) -> None:
        """A ``core.editing.model.Progress``: the bar at its step, the speed once timed; None hides the bar."""
        if progress is None:
            self.progress.hide()
            return
        self.progress.setMaximum(max(1, progress.total))
        self.progress.setValue(progress.step)
        if progress.ms_per_step is not None:
            self.speed_label.setText(f"{progress.ms_per_step:.0f} ms/step")
        self.progress.show()

    def set_time(self, seconds: float, frame: int) -> None:
        self.time_label.setText(f"{int(seconds // 60)}:{seconds % 60:05.2f}  frame {frame}")

    def set_playing(self, playing: bool, audible: bool) -> None:
        self.play_label.setText(("▶ playing" + ("" if audible else " (silent)")) if playing else "")
