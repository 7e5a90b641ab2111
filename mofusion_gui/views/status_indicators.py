"""The status bar's permanent indicators: sampling progress and speed, the playhead's time, playing or not."""
from __future__ import annotations

from PySide6.QtWidgets import QLabel, QProgressBar, QStatusBar


class StatusIndicators:
    """The widgets a status bar shows at its right; controllers set them, the window owns the bar."""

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

    def start_progress(self, total: int) -> None:
        self.progress.setMaximum(max(1, total))
        self.progress.setValue(0)
        self.progress.show()

    def set_progress(self, index: int, total: int, ms_per_step: float) -> None:
        self.progress.setMaximum(max(1, total))
        self.progress.setValue(index + 1)
        self.speed_label.setText(f"{ms_per_step:.0f} ms/step")

    def hide_progress(self) -> None:
        self.progress.hide()

    def set_time(self, seconds: float, frame: int) -> None:
        self.time_label.setText(f"{int(seconds // 60)}:{seconds % 60:05.2f}  frame {frame}")

    def set_playing(self, playing: bool, audible: bool) -> None:
        self.play_label.setText(("▶ playing" + ("" if audible else " (silent)")) if playing else "")
