"""The Live panel: an input to listen to, Start/Stop, the latency line and what became of the take.

It follows the model's ``core.editing.live_status.LiveStatus`` (:meth:`LivePanel.watch`: the inputs offered and
the one chosen, the session's state, the latency line, the last message, the take kept), whose setters take plain
values, and says what the user asks through Qt signals; :class:`mofusion_gui.controllers.live.LiveController`
runs the session and changes the status.
"""
from __future__ import annotations

from pathlib import Path

from PySide6.QtCore import Signal
from PySide6.QtWidgets import (
    QComboBox,
    QHBoxLayout,
    QLabel,
    QLineEdit,
    QPushButton,
    QVBoxLayout,
    QWidget,
)

FILE_ENTRY = "Play a file in real time…"
_FILE_WANTED = "__file__"
_LEVEL_COLOUR = {"error": "#e06c60", "warning": "#e0b050", "info": ""}


class LivePanel(QWidget):
    start_clicked = Signal(str, str)     # (input name, style prompt)
    stop_clicked = Signal()
    file_wanted = Signal()               # the user chose "Play a file in real time…"
    input_chosen = Signal(str)           # the user chose an input offered (its name)
    refresh_clicked = Signal()
    open_clicked = Signal()              # open the kept take in the editor

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        col = QVBoxLayout(self)
        col.setContentsMargins(6, 6, 6, 6)
        col.addWidget(QLabel("Listen to"))
        row = QHBoxLayout()
        self.input_box = QComboBox()
        self.input_box.setMinimumContentsLength(8)
        self.input_box.setSizeAdjustPolicy(QComboBox.SizeAdjustPolicy.AdjustToMinimumContentsLengthWithIcon)
        self.input_box.activated.connect(self._on_activated)
        self.input_box.setToolTip("A recording device, what this computer plays (a PulseAudio monitor), or a file "
                                  "played in real time as a stand-in for one")
        row.addWidget(self.input_box, 1)
        self.refresh_button = QPushButton("Refresh")
        self.refresh_button.setToolTip("List the inputs again (a device plugged in since)")
        self.refresh_button.clicked.connect(self.refresh_clicked.emit)
        row.addWidget(self.refresh_button)
        col.addLayout(row)
        self.style_edit = QLineEdit()
        self.style_edit.setPlaceholderText("style prompt (optional), e.g. waltz")
        col.addWidget(self.style_edit)
        row = QHBoxLayout()
        self.start_button = QPushButton("Start")
        self.start_button.clicked.connect(self._on_start)
        self.stop_button = QPushButton("Stop")
        self.stop_button.clicked.connect(self.stop_clicked.emit)
        row.addWidget(self.start_button)
        row.addWidget(self.stop_button)
        col.addLayout(row)
        self.state_label = QLabel("Stopped")
        self.state_label.setWordWrap(True)
        self.stats_label = QLabel("latency —")
        self.stats_label.setWordWrap(True)
        self.stats_label.setStyleSheet("font-weight: bold")
        self.stats_label.setToolTip("From the sound reaching the input to the move it causes being shown; an "
                                    "overrun is a frame due before it was made (the dance waits for it)")
        self.message_label = QLabel("")
        self.message_label.setWordWrap(True)
        for label in (self.state_label, self.stats_label, self.message_label):
            col.addWidget(label)
        self.open_button = QPushButton("Open the take in the editor")
        self.open_button.clicked.connect(self.open_clicked.emit)
        col.addWidget(self.open_button)
        col.addStretch(1)
        self._offered: tuple = ()             # the inputs of the last status shown
        self.set_inputs([])
        self.set_running(False)
        self.set_take(None)

    def watch(self, model) -> None:
        """Show ``model``'s live status (a ``core.editing.EditorModel``'s ``live_status``) whenever it changes."""
        model.live_status_changed.connect(lambda: self.show_status(model.live_status))

    def show_status(self, status) -> None:
        """Show a ``core.editing.live_status.LiveStatus``; the inputs are listed again only when they change (the
        choice is kept where it is still offered), the one it names is chosen."""
        if status.inputs != self._offered:
            self._offered = status.inputs
            self.set_inputs(status.inputs)
        if status.input is not None and status.input != self.input_name():
            i = self.input_box.findData(status.input)
            if i >= 0:
                self.input_box.setCurrentIndex(i)
        self.set_running(status.running, status.line or None)
        self.set_stats(status.stats)
        self.show_message(status.level, status.message)
        self.set_take(status.take)

    # --- what is shown (plain values) ------------------------------------------------------------------
    def set_inputs(self, inputs, current: str | None = None) -> None:
        """``inputs``: ``(label, name)`` pairs; the file entry is always last."""
        keep = current if current is not None else self.input_name()
        box = self.input_box
        box.clear()
        for label, name in inputs:
            box.addItem(label, name)
        box.addItem(FILE_ENTRY, _FILE_WANTED)
        i = box.findData(keep) if keep else -1
        box.setCurrentIndex(i if i >= 0 else 0)

    def add_file(self, path) -> None:
        """Offer ``path`` (played in real time) and choose it."""
        name = f"file:{path}"
        i = self.input_box.findData(name)
        if i < 0:
            i = self.input_box.count() - 1
            self.input_box.insertItem(i, f"File: {Path(path).name}", name)
        self.input_box.setCurrentIndex(i)

    def input_name(self) -> str | None:
        data = self.input_box.currentData()
        return None if data in (None, _FILE_WANTED) else str(data)

    def set_running(self, running: bool, state: str | None = None) -> None:
        self.start_button.setEnabled(not running)
        self.stop_button.setEnabled(running)
        self.input_box.setEnabled(not running)
        self.refresh_button.setEnabled(not running)
        self.style_edit.setEnabled(not running)
        self.state_label.setText(state or ("Live" if running else "Stopped"))

    def set_stats(self, text: str) -> None:
        self.stats_label.setText(text)

    def stats_text(self) -> str:
        return self.stats_label.text()

    def show_message(self, level: str, text: str) -> None:
        colour = _LEVEL_COLOUR.get(level, "")
        self.message_label.setStyleSheet(f"color: {colour}" if colour else "")
        self.message_label.setText(text)

    def message_text(self) -> str:
        return self.message_label.text()

    def set_take(self, path) -> None:
        """The take kept (offered to open in the editor), or None."""
        self.open_button.setVisible(path is not None)
        self.open_button.setToolTip(str(path) if path is not None else "")

    # --- what the user asks --------------------------------------------------------------------------
    def _on_activated(self, index: int) -> None:
        data = self.input_box.itemData(index)
        if data == _FILE_WANTED:
            self.file_wanted.emit()
        elif data is not None:
            self.input_chosen.emit(str(data))

    def _on_start(self) -> None:
        name = self.input_name()
        if name is None:
            self.show_message("warning", "Choose an input first (or a file to play in real time).")
            return
        self.start_clicked.emit(name, self.style_edit.text().strip())
