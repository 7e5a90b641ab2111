"""The song's tempo in the controls: what it is ("128.0 BPM, 4/4", tracked or corrected) and the ways to correct
it: halve, double, tap, type a tempo, choose the meter, or go back to the tracked tempo.

It shows plain values and emits what the user asked for; the tempo controller makes each an undoable edit
(``core.editing.commands.TempoCommand``). :meth:`TempoControls.watch` follows the model's tempo.
"""
from __future__ import annotations

from PySide6.QtCore import Signal
from PySide6.QtWidgets import QComboBox, QDoubleSpinBox, QGridLayout, QLabel, QPushButton, QWidget

from core.editing.tempo import MAX_BPM, METERS, MIN_BPM, Tempo

from ..shortcuts import SHORTCUTS


class TempoControls(QWidget):
    halve_clicked = Signal()
    double_clicked = Signal()
    tap_clicked = Signal()
    reset_clicked = Signal()
    bpm_typed = Signal(float)
    meter_chosen = Signal(int)

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        grid = QGridLayout(self)
        grid.setContentsMargins(0, 0, 0, 0)
        grid.setHorizontalSpacing(4)
        grid.setVerticalSpacing(3)
        self.label = QLabel("no song")
        self.label.setToolTip("the song's tempo and meter: as the beat tracker found them, or as corrected")
        self.bpm = QDoubleSpinBox()
        self.bpm.setRange(MIN_BPM - 1.0, MAX_BPM)      # the bottom value stands for "no tempo yet"
        self.bpm.setSpecialValueText("— BPM")
        self.bpm.setDecimals(1)
        self.bpm.setSuffix(" BPM")
        self.bpm.setKeyboardTracking(False)
        self.bpm.setToolTip("type the song's tempo (beats a minute at the level you dance to)")
        self.meter = QComboBox()
        self.meter.addItems([f"{m}/4" for m in METERS])
        self.meter.setToolTip("beats to a bar (a waltz is 3/4): the bar re-roll and the bar phase follow it")
        self.halve = QPushButton("½")
        self.halve.setToolTip("Halve the tempo (the tracker found twice the tempo you dance to)")
        self.double = QPushButton("×2")
        self.double.setToolTip("Double the tempo (the tracker found half the tempo you dance to)")
        self.tap = QPushButton("Tap")
        self.tap.setToolTip(f"Tap along with the beat: the tempo of your last taps ({SHORTCUTS['tap_tempo'][0]})")
        self.reset = QPushButton("Tracked")
        self.reset.setToolTip("Back to the tempo the beat tracker found")
        for b in (self.halve, self.double):
            b.setMaximumWidth(40)
        grid.addWidget(self.label, 0, 0, 1, 4)
        grid.addWidget(self.bpm, 1, 0, 1, 2)
        grid.addWidget(self.meter, 1, 2, 1, 2)
        grid.addWidget(self.halve, 2, 0)
        grid.addWidget(self.double, 2, 1)
        grid.addWidget(self.tap, 2, 2)
        grid.addWidget(self.reset, 2, 3)
        self.halve.clicked.connect(self.halve_clicked)
        self.double.clicked.connect(self.double_clicked)
        self.tap.clicked.connect(self.tap_clicked)
        self.reset.clicked.connect(self.reset_clicked)
        self.bpm.valueChanged.connect(self._typed)
        self.meter.currentIndexChanged.connect(self._meter)
        self._quiet = False
        self.set_tempo(None)

    def watch(self, model) -> None:
        """Show ``model``'s tempo (a ``core.editing.EditorModel``) whenever it changes, and while a song loads
        what its tempo waits for."""
        def show():
            st = model.song_status
            self.set_tempo(model.tempo)
            if st.loading and model.audio is None:
                self.label.setText(f"waiting for {st.waiting_for()}…")
        model.tempo_changed.connect(show)
        model.song_status_changed.connect(show)

    def set_tempo(self, tempo: Tempo | None) -> None:
        """``None``: no song; a tempo whose ``bpm`` is None: a song without a beat (a tempo can still be typed)."""
        self._quiet = True
        try:
            if tempo is None:
                self.label.setText("no song")
                self.bpm.setValue(self.bpm.minimum())
                self.meter.setCurrentIndex(METERS.index(4))
            else:
                how = "corrected" if tempo.corrected else "tracked"
                self.label.setText(f"{tempo.label()} ({how})" if tempo.bpm is not None else tempo.label())
                if tempo.bpm is not None:
                    self.bpm.setValue(tempo.bpm)
                self.meter.setCurrentIndex(METERS.index(tempo.beats_per_bar) if tempo.beats_per_bar in METERS
                                           else METERS.index(4))
            has_song, has_tempo = tempo is not None, tempo is not None and tempo.bpm is not None
            for w in (self.bpm, self.tap):
                w.setEnabled(has_song)
            for w in (self.halve, self.double, self.meter):
                w.setEnabled(has_tempo)
            self.reset.setEnabled(has_song and tempo.corrected)
        finally:
            self._quiet = False

    def _typed(self, value: float) -> None:
        if not self._quiet and value >= MIN_BPM:
            self.bpm_typed.emit(float(value))

    def _meter(self, index: int) -> None:
        if not self._quiet and index >= 0:
            self.meter_chosen.emit(METERS[index])
