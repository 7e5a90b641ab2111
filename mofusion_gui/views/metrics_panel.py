"""A compact table of named metrics: name, value, unit; hovering a row explains the metric."""
from __future__ import annotations

import math
from collections.abc import Mapping

from PySide6.QtCore import Qt
from PySide6.QtWidgets import QGridLayout, QLabel, QVBoxLayout, QWidget

from . import colors

# Lengths are shown to a fixed resolution: bone lengths measured on float32 positions (metres) scatter by
# about 1e-5 mm on a perfectly rigid skeleton, and four significant digits of that noise ("2.516e-05 mm")
# read as a real error. Hundredths of a millimetre are far above that floor and below anything visible.
LENGTH_DECIMALS = {"mm": 2, "cm": 3, "m": 5}


def format_value(value, unit: str = "") -> str:
    """Four significant digits for numbers (a fixed resolution for lengths in mm, cm or m, see
    :data:`LENGTH_DECIMALS`), an em dash for missing or non-finite ones."""
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float) or hasattr(value, "__float__"):
        try:
            v = float(value)
        except (TypeError, ValueError):
            return str(value)
        if not math.isfinite(v):
            return "—"
        decimals = LENGTH_DECIMALS.get(str(unit or "").strip())
        if decimals is not None:
            text = f"{v:.{decimals}f}"
            return text[1:] if text.startswith("-") and float(text) == 0.0 else text   # no "-0.00"
        return f"{v:.4g}"
    return str(value)


class MetricsPanel(QWidget):
    """``set_metrics({name: (value, unit, tooltip)})``; rows keep the dict's order."""

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        self._grid = QGridLayout()
        self._grid.setContentsMargins(6, 4, 6, 4)
        self._grid.setHorizontalSpacing(10)
        self._grid.setVerticalSpacing(3)
        self._grid.setColumnStretch(1, 1)
        self._rows: dict[str, tuple[QLabel, QLabel, QLabel]] = {}
        self._empty = QLabel("no metrics yet")
        self._empty.setStyleSheet(f"color: {colors.AXIS};")
        self.note = QLabel()                  # what the figures leave out ("7.5 s of the dance has no music")
        self.note.setWordWrap(True)
        self.note.setVisible(False)
        outer = QVBoxLayout(self)
        outer.setContentsMargins(0, 0, 0, 0)
        outer.addLayout(self._grid)
        outer.addWidget(self._empty)
        outer.addWidget(self.note)
        outer.addStretch(1)

    def watch(self, model) -> None:
        """Show ``model``'s metrics whenever they change."""
        from core.editing.song import music_gap_note

        def show():
            self.set_metrics(model.metrics)
            song = model.audio.duration if model.audio is not None else None
            self.set_note(music_gap_note(model.duration, song, model.fps) if model.motion is not None else "")
        model.metrics_changed.connect(show)

    def set_note(self, text: str) -> None:
        self.note.setText(text)
        self.note.setVisible(bool(text))

    def set_metrics(self, metrics: Mapping[str, tuple]) -> None:
        """Show ``name -> (value, unit, tooltip)``; rows for names no longer given disappear."""
        parsed = {}
        for name, entry in metrics.items():
            if not isinstance(entry, (tuple, list)) or len(entry) != 3:
                raise ValueError(f"metric {name!r} must be given as (value, unit, tooltip), got {entry!r}")
            parsed[str(name)] = entry
        if list(parsed) != list(self._rows):
            self._rebuild(list(parsed))
        for name, (value, unit, tip) in parsed.items():
            name_l, value_l, unit_l = self._rows[name]
            value_l.setText(format_value(value, unit))
            unit_l.setText(str(unit or ""))
            tip = str(tip or "")
            for w in (name_l, value_l, unit_l):
                w.setToolTip(tip)
        self._empty.setVisible(not parsed)

    def clear(self) -> None:
        self.set_metrics({})

    def names(self) -> list[str]:
        return list(self._rows)

    def value_text(self, name: str) -> str:
        return self._row(name)[1].text()

    def unit_text(self, name: str) -> str:
        return self._row(name)[2].text()

    def tooltip(self, name: str) -> str:
        return self._row(name)[0].toolTip()

    def _row(self, name: str) -> tuple[QLabel, QLabel, QLabel]:
        try:
            return self._rows[name]
        except KeyError:
            raise KeyError(f"no metric {name!r} is shown; shown: {', '.join(self._rows) or 'none'}") from None

    def _rebuild(self, names: list[str]) -> None:
        for labels in self._rows.values():
            for w in labels:
                self._grid.removeWidget(w)
                w.deleteLater()
        self._rows = {}
        for r, name in enumerate(names):
            name_l = QLabel(name)
            value_l = QLabel()
            value_l.setAlignment(Qt.AlignmentFlag.AlignRight | Qt.AlignmentFlag.AlignVCenter)
            value_l.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
            f = value_l.font()
            f.setBold(True)
            value_l.setFont(f)
            unit_l = QLabel()
            unit_l.setStyleSheet(f"color: {colors.AXIS};")
            self._grid.addWidget(name_l, r, 0)
            self._grid.addWidget(value_l, r, 1)
            self._grid.addWidget(unit_l, r, 2)
            self._rows[name] = (name_l, value_l, unit_l)


__all__ = ["LENGTH_DECIMALS", "MetricsPanel", "format_value"]
