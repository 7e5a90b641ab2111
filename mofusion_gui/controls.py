"""The controls dock: song and prompt, sampler settings, pin enforcement, editing and variations.

It edits a :class:`GenerationSettings` and emits what the user asked for (the main window hands that to the
controllers); :meth:`ControlsDock.watch` subscribes it to the editing model, whose state it then shows.
"""
from __future__ import annotations

import dataclasses
import random

from PySide6.QtCore import Qt, Signal
from PySide6.QtWidgets import (
    QCheckBox,
    QComboBox,
    QDockWidget,
    QDoubleSpinBox,
    QFormLayout,
    QGridLayout,
    QGroupBox,
    QHBoxLayout,
    QLabel,
    QLineEdit,
    QPushButton,
    QScrollArea,
    QSpinBox,
    QVBoxLayout,
    QWidget,
)

from core import limits as L
from core.editing.pins import JOINT_GROUPS, Pins
from core.editing.settings import MAX_SEED, GenerationSettings
from core.request_settings import SETTINGS

from .shortcuts import SHORTCUTS
from .views.tempo_controls import TempoControls

NO_STYLE = "(no style)"


def pins_summary(pins: Pins) -> str:
    """"2 keyframes; seed 30 frames; arms": what is pinned, in a few words."""
    parts = []
    if pins.keyframes:
        parts.append(f"{len(pins.keyframes)} keyframe{'s' * (len(pins.keyframes) != 1)}")
    seed = pins.seed_range
    if seed:
        parts.append(f"seed {seed[1] - seed[0]} frames")
    if pins.joint_pins:
        parts.append(", ".join(sorted({p.group or 'joints' for p in pins.joint_pins})))
    return "; ".join(parts) or "no pins"


def request_widget(name: str) -> QWidget:
    """The control of the :class:`RequestSettings` field ``name``, made from its declaration
    (:data:`core.request_settings.SETTINGS`): its kind, range or choices, step and tooltip."""
    s = SETTINGS[name]
    if s.kind == "choice":
        w = QComboBox()
        w.addItems(s.choices)
    elif s.kind == "switch":
        w = QCheckBox(s.label)
    elif s.kind == "whole":
        w = QSpinBox()
        w.setRange(int(s.low), int(min(s.high, MAX_SEED)))     # a Qt spin box holds 32-bit integers
    else:
        w = QDoubleSpinBox()
        w.setDecimals(2)
        w.setSingleStep(s.step)
        w.setRange(s.low + (s.step if s.low_open else 0.0), s.high)
    w.setToolTip(s.help)
    return w


def _value(w: QWidget):
    if isinstance(w, QComboBox):
        return w.currentText()
    if isinstance(w, QCheckBox):
        return w.isChecked()
    return w.value()


def _show(w: QWidget, value) -> None:
    if isinstance(w, QComboBox):
        w.setCurrentText(value)
    elif isinstance(w, QCheckBox):
        w.setChecked(bool(value))
    else:
        w.setValue(value)


def _tip(text: str, action: str | None = None) -> str:
    return f"{text} ({SHORTCUTS[action][0]})" if action else text


class ControlsDock(QDockWidget):
    generate_clicked = Signal()
    cancel_clicked = Signal()
    open_audio_clicked = Signal()
    settings_edited = Signal()
    pin_keyframe_clicked = Signal()
    pin_seed_clicked = Signal()
    pin_group_clicked = Signal(str)
    unpin_clicked = Signal()
    clear_pins_clicked = Signal()
    resample_clicked = Signal()
    candidate_selected = Signal(int)
    keep_clicked = Signal()
    reroll_clicked = Signal()

    def __init__(self, parent: QWidget | None = None):
        super().__init__("Controls", parent)
        self.setObjectName("controls_dock")
        self.setFeatures(QDockWidget.DockWidgetFeature.DockWidgetMovable
                         | QDockWidget.DockWidgetFeature.DockWidgetFloatable)
        # the controls of the request's settings, one per field shown, each made from the field's declaration
        self._request = {name: request_widget(name) for name in (
            "tempo_lock", "sampler", "steps", "full_pass_every", "guidance_music", "guidance_text", "guide_until", "seed",
            "candidates", "enforcement", "impute_until", "inbetween_strength", "rigid", "plant_feet", "warm_strength")}
        body = QWidget()
        col = QVBoxLayout(body)
        col.setContentsMargins(6, 6, 6, 6)
        col.addWidget(self._music_group())
        col.addWidget(self._sampler_group())
        col.addWidget(self._pins_group())
        col.addLayout(self._run_buttons())
        col.addWidget(self._edit_group())
        col.addWidget(self._variation_group())
        col.addStretch(1)
        scroll = QScrollArea()
        scroll.setWidgetResizable(True)
        scroll.setWidget(body)
        scroll.setHorizontalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        self.setWidget(scroll)
        # wide enough for every row; the scroll area only ever scrolls vertically
        body.adjustSize()
        scroll.setMinimumWidth(max(body.sizeHint().width(), body.minimumSizeHint().width())
                               + scroll.verticalScrollBar().sizeHint().width() + 44)
        self._quiet = False
        self._base = GenerationSettings()
        for w in self._request.values():
            signal = {QComboBox: "currentIndexChanged", QCheckBox: "toggled"}.get(type(w), "valueChanged")
            getattr(w, signal).connect(self._edited)
        self.length.valueChanged.connect(self._edited)
        for w in (self.live_resample, self.warm_start):
            w.toggled.connect(self._edited)
        self.text.editingFinished.connect(self._edited)
        self.style.currentIndexChanged.connect(self._edited)
        self.warm_start.toggled.connect(self.warm_strength.setEnabled)
        self.set_settings(GenerationSettings())
        self.style.setVisible(False)              # until a model that knows styles is loaded
        self.style_label.setVisible(False)
        self.set_candidates(0, 0)
        self.set_busy(False)

    # --- construction ------------------------------------------------------------------------------
    def _music_group(self) -> QGroupBox:
        box = QGroupBox("Song and prompt")
        form = QFormLayout(box)
        row = QHBoxLayout()
        self.audio_label = QLabel("no song")
        self.audio_label.setWordWrap(True)
        # two lines always: a long name with its loading state wraps instead of being cut off
        self.audio_label.setMinimumHeight(2 * self.audio_label.fontMetrics().lineSpacing() + 2)
        self.open_audio = QPushButton("Open…")
        self.open_audio.setToolTip("Open a song (wav, flac, ogg, mp3); you can also drop a file on the window")
        self.open_audio.clicked.connect(self.open_audio_clicked)
        row.addWidget(self.audio_label, 1)
        row.addWidget(self.open_audio)
        form.addRow("Song", row)
        self.tempo = TempoControls()
        form.addRow("Tempo", self.tempo)
        self.style = QComboBox()
        self.style.setToolTip("the dance styles this model was trained with; joined to the prompt")
        self.style.addItem(NO_STYLE)
        self.style_label = QLabel("Style")
        form.addRow(self.style_label, self.style)
        self.text = QLineEdit()
        self.text.setPlaceholderText("optional text prompt, e.g. 'a person spins'")
        form.addRow("Prompt", self.text)
        self.length = QDoubleSpinBox()
        self.length.setRange(0.5, L.REQUEST_SECONDS)
        self.length.setDecimals(1)
        self.length.setSingleStep(0.5)
        self.length.setSuffix(" s")
        form.addRow("Length", self.length)
        self.tempo_lock = self._request["tempo_lock"]
        form.addRow(self.tempo_lock)
        return box

    def _sampler_group(self) -> QGroupBox:
        box = QGroupBox("Sampler")
        form = QFormLayout(box)
        self.sampler, self.steps = self._request["sampler"], self._request["steps"]
        row = QHBoxLayout()
        row.addWidget(self.sampler, 1)
        row.addWidget(QLabel("steps"))
        row.addWidget(self.steps)
        form.addRow("Solver", row)
        self.full_pass_every = self._request["full_pass_every"]
        form.addRow("Full pass every", self.full_pass_every)
        self.guidance_music, self.guidance_text = self._request["guidance_music"], self._request["guidance_text"]
        row = QHBoxLayout()
        row.addWidget(QLabel("music"))
        row.addWidget(self.guidance_music)
        row.addWidget(QLabel("text"))
        row.addWidget(self.guidance_text)
        self.guide_until = self._request["guide_until"]
        row.addWidget(QLabel("until"))
        row.addWidget(self.guide_until)
        form.addRow("Guidance", row)
        self.seed = self._request["seed"]
        self.new_seed = QPushButton("New seed")
        self.new_seed.setToolTip(_tip("Pick a random seed", "new_seed"))
        self.new_seed.clicked.connect(self.randomize_seed)
        row = QHBoxLayout()
        row.addWidget(self.seed, 1)
        row.addWidget(self.new_seed)
        form.addRow("Seed", row)
        self.n_candidates = self._request["candidates"]
        form.addRow("Candidates", self.n_candidates)
        return box

    def _pins_group(self) -> QGroupBox:
        box = QGroupBox("Pins")
        form = QFormLayout(box)
        self.enforcement = self._request["enforcement"]
        form.addRow("Enforce", self.enforcement)
        self.impute_until = self._request["impute_until"]
        form.addRow("Impute until", self.impute_until)
        # keys at the first and last frame, joined by a model with an in-betweener: how much texture the diffusion
        # adds on top of its most likely in-between
        self.inbetween_strength = self._request["inbetween_strength"]
        form.addRow("Keys' texture", self.inbetween_strength)
        self.rigid, self.plant_feet = self._request["rigid"], self._request["plant_feet"]
        form.addRow(self.rigid)
        form.addRow(self.plant_feet)
        self.live_resample = QCheckBox("Resample live when pins change")
        form.addRow(self.live_resample)
        self.warm_start = QCheckBox("Warm start from the current motion")
        self.warm_strength = self._request["warm_strength"]
        row = QHBoxLayout()
        row.addWidget(self.warm_start, 1)
        row.addWidget(self.warm_strength)
        form.addRow(row)
        return box

    def _run_buttons(self) -> QHBoxLayout:
        row = QHBoxLayout()
        self.generate = QPushButton("Generate")
        self.generate.setToolTip(_tip("Generate a dance with these settings", "generate"))
        self.generate.setDefault(True)
        self.generate.clicked.connect(self.generate_clicked)
        self.cancel = QPushButton("Cancel")
        self.cancel.setToolTip(_tip("Stop the running generation", "cancel"))
        self.cancel.clicked.connect(self.cancel_clicked)
        row.addWidget(self.generate, 2)
        row.addWidget(self.cancel, 1)
        return row

    def _edit_group(self) -> QGroupBox:
        box = QGroupBox("Edit")
        grid = QGridLayout(box)
        self.pin_keyframe = QPushButton("Pin keyframe")
        self.pin_keyframe.setToolTip(_tip("Pin the pose at the playhead", "pin_keyframe"))
        self.pin_keyframe.clicked.connect(self.pin_keyframe_clicked)
        self.pin_seed = QPushButton("Pin seed range")
        self.pin_seed.setToolTip("Pin the loop region (or everything up to the playhead) and forecast the rest")
        self.pin_seed.clicked.connect(self.pin_seed_clicked)
        self.joint_group = QComboBox()
        self.joint_group.addItems(JOINT_GROUPS)
        self.pin_group = QPushButton("Pin group")
        self.pin_group.setToolTip("Pin these joints over the loop region (root: the root path); "
                                  "without the root they are held relative to it")
        self.pin_group.clicked.connect(lambda: self.pin_group_clicked.emit(self.joint_group.currentText()))
        self.unpin = QPushButton("Unpin here")
        self.unpin.setToolTip(_tip("Remove the pins covering the playhead", "unpin"))
        self.unpin.clicked.connect(self.unpin_clicked)
        self.clear_pins = QPushButton("Clear pins")
        self.clear_pins.clicked.connect(self.clear_pins_clicked)
        self.resample = QPushButton("Resample")
        self.resample.setToolTip("Resample the unpinned frames now")
        self.resample.clicked.connect(self.resample_clicked)
        self.pins_label = QLabel("no pins")
        grid.addWidget(self.pin_keyframe, 0, 0)
        grid.addWidget(self.pin_seed, 0, 1)
        grid.addWidget(self.joint_group, 1, 0)
        grid.addWidget(self.pin_group, 1, 1)
        grid.addWidget(self.unpin, 2, 0)
        grid.addWidget(self.clear_pins, 2, 1)
        grid.addWidget(self.resample, 3, 0)
        grid.addWidget(self.pins_label, 3, 1)
        return box

    def _variation_group(self) -> QGroupBox:
        box = QGroupBox("Variations")
        grid = QGridLayout(box)
        self.candidate_box = QComboBox()
        self.candidate_box.setToolTip("the candidates of the last generation; the others show as ghosts")
        self.candidate_box.currentIndexChanged.connect(self._candidate_changed)
        self.keep = QPushButton("Keep")
        self.keep.setToolTip("Keep the shown candidate and drop the others")
        self.keep.clicked.connect(self.keep_clicked)
        self.reroll = QPushButton("Re-roll window")
        self.reroll.setToolTip(_tip("Redraw only the selected window (purple), its surroundings pinned", "reroll"))
        self.reroll.clicked.connect(self.reroll_clicked)
        grid.addWidget(self.candidate_box, 0, 0)
        grid.addWidget(self.keep, 0, 1)
        grid.addWidget(self.reroll, 1, 0, 1, 2)
        return box

    # --- the model it shows ---------------------------------------------------------------------------
    def watch(self, model) -> None:
        """Show ``model``'s (a ``core.editing.EditorModel``) settings, candidates, pins, song, loaded model
        and busy state whenever they change."""
        model.settings_changed.connect(lambda: self.set_settings(model.settings))
        model.candidates_changed.connect(lambda: self.set_candidates(len(model.candidates), model.candidate_index))
        model.pins_changed.connect(lambda: self.set_pins_summary(pins_summary(model.pins)))
        model.generating_changed.connect(self.set_busy)

        def checkpoint():
            info = model.checkpoint
            if info is not None:
                self.set_conditioning(info.has_music, info.has_text, info.config.styles, info.config.tempo_lock_available)
        model.song_status_changed.connect(lambda: self.set_audio_name(model.song_status.label()))
        model.checkpoint_changed.connect(checkpoint)
        self.tempo.watch(model)

    # --- state -------------------------------------------------------------------------------------
    def settings(self) -> GenerationSettings:
        """The last settings given to :meth:`set_settings` with what the widgets show now."""
        style = self.style.currentText() if self.style.currentIndex() > 0 else ""
        shown = {name: _value(w) for name, w in self._request.items()}
        shown["tempo_lock"] = shown["tempo_lock"] and self.tempo_lock.isEnabled()
        return dataclasses.replace(
            self._base, sampling=self._base.sampling.replaced(**shown), text=self.text.text().strip(), style=style,
            length_s=self.length.value(), live_resample=self.live_resample.isChecked(),
            warm_start=self.warm_start.isChecked())

    def set_settings(self, s: GenerationSettings) -> None:
        self._quiet = True
        self._base = dataclasses.replace(s)
        try:
            self.text.setText(s.text)
            i = self.style.findText(s.style) if s.style else 0
            self.style.setCurrentIndex(max(0, i))
            self.length.setValue(s.length_s)
            for name, w in self._request.items():
                _show(w, getattr(s.sampling, name))
            self.live_resample.setChecked(s.live_resample)
            self.warm_start.setChecked(s.warm_start)
            self.warm_strength.setEnabled(s.warm_start)
        finally:
            self._quiet = False

    def set_conditioning(self, has_music: bool, has_text: bool, styles=(), tempo_lock: bool = False) -> None:
        """What the loaded model is conditioned on; the style drop-down shows only when it knows styles, and
        Tempo lock is offered only by a model trained with its styles' tempi."""
        self.guidance_music.setEnabled(has_music)
        self.tempo_lock.setEnabled(bool(tempo_lock))
        self.tempo_lock.setToolTip(self.tempo_lock.toolTip().split(" [")[0] + (
            "" if tempo_lock else " [this model was trained without style tempi]"))
        self.text.setEnabled(has_text)
        self.guidance_text.setEnabled(has_text)
        if not has_text:
            self.text.setPlaceholderText("this model takes no text prompt")
        self._quiet = True
        try:
            keep = self.style.currentText()
            self.style.clear()
            self.style.addItems([NO_STYLE] + list(styles))
            self.style.setCurrentIndex(max(0, self.style.findText(keep)))
        finally:
            self._quiet = False
        shown = bool(styles) and has_text
        self.style.setVisible(shown)
        self.style_label.setVisible(shown)

    def set_audio_name(self, name: str | None) -> None:
        self.audio_label.setText(name or "no song")

    def set_busy(self, busy: bool) -> None:
        self.cancel.setEnabled(busy)

    def set_pins_summary(self, text: str) -> None:
        self.pins_label.setText(text)

    def set_candidates(self, n: int, index: int) -> None:
        self.candidate_box.blockSignals(True)
        try:
            self.candidate_box.clear()
            self.candidate_box.addItems([f"candidate {k + 1} of {n}" for k in range(n)] or ["one motion"])
            self.candidate_box.setCurrentIndex(index if n else 0)
        finally:
            self.candidate_box.blockSignals(False)
        self.candidate_box.setEnabled(n > 1)
        self.keep.setEnabled(n > 1)

    def randomize_seed(self) -> None:
        self.seed.setValue(random.randint(0, MAX_SEED))

    def _edited(self, *_args) -> None:
        if not self._quiet:
            self.settings_edited.emit()

    def _candidate_changed(self, index: int) -> None:
        if index >= 0:
            self.candidate_selected.emit(index)
