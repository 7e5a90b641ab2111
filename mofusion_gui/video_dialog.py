"""File > Export > MP4: the video's size (720p, 1080p or the viewport's) and the overlays drawn with the dancer."""
from __future__ import annotations

from PySide6.QtWidgets import QCheckBox, QComboBox, QDialog, QDialogButtonBox, QFormLayout, QLabel, QWidget

from .export import VIDEO_SIZES, VideoOptions

SIZE_LABELS = {"720p": "720p (1280 x 720)", "1080p": "1080p (1920 x 1080)"}
OVERLAYS = (("keyframes", "Pinned keyframes (ghosts)"), ("candidates", "Other candidates (ghosts)"),
            ("trail", "Root trail on the floor"))


class VideoExportDialog(QDialog):
    """Choose how the MP4 is rendered; :meth:`options` is the choice. It opens on ``initial`` (the last one)."""

    def __init__(self, viewport_size: tuple[int, int], initial: VideoOptions | None = None,
                 parent: QWidget | None = None):
        super().__init__(parent)
        initial = VideoOptions() if initial is None else initial
        self.setWindowTitle("Export MP4")
        form = QFormLayout(self)
        self.size = QComboBox()
        for key in VIDEO_SIZES:
            text = SIZE_LABELS.get(key, f"The viewport's size ({viewport_size[0]} x {viewport_size[1]})")
            self.size.addItem(text, key)
        self.size.setCurrentIndex(list(VIDEO_SIZES).index(initial.size))
        form.addRow("Size", self.size)
        form.addRow(QLabel("Draw with the dancer:"))
        self.overlays = {}
        for name, text in OVERLAYS:
            box = QCheckBox(text)
            box.setChecked(getattr(initial, name))
            self.overlays[name] = box
            form.addRow(box)
        buttons = QDialogButtonBox(QDialogButtonBox.StandardButton.Ok | QDialogButtonBox.StandardButton.Cancel)
        buttons.button(QDialogButtonBox.StandardButton.Ok).setText("Choose file…")
        buttons.button(QDialogButtonBox.StandardButton.Ok).setDefault(True)
        buttons.accepted.connect(self.accept)
        buttons.rejected.connect(self.reject)
        form.addRow(buttons)

    def options(self) -> VideoOptions:
        return VideoOptions(size=self.size.currentData(), **{k: b.isChecked() for k, b in self.overlays.items()})
