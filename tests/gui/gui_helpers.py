"""Helpers the GUI tests share: generated click songs with known beats, and a wait for an editing-model event
(``core.editing.events.Event``: plain callbacks, not Qt signals, so ``qtbot.waitSignal`` cannot wait on it)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import soundfile as sf


def shown(qtbot, widget, width: int, height: int):
    """``widget`` owned by the test, resized, shown and exposed."""
    qtbot.addWidget(widget)
    widget.resize(width, height)
    widget.show()
    qtbot.waitExposed(widget)
    return widget


def write_clicks(path: Path, seconds: float, every: float = 0.5) -> Path:
    """A song of clicks ``every`` seconds (0.5: 120 bpm)."""
    sr = 16000
    y = np.zeros(int(seconds * sr), dtype=np.float32)
    t = np.arange(int(0.03 * sr)) / sr
    click = (0.8 * np.sin(2 * np.pi * 1000 * t) * np.exp(-t * 120)).astype(np.float32)
    for beat in np.arange(0.0, seconds, every):
        i = int(beat * sr)
        y[i:i + len(click)] += click[: len(y) - i]
    sf.write(path, y, sr)
    return path


class EventWaiter:
    """``with waiter.event(model.audio_changed):`` runs the block and waits until the event has fired."""

    def __init__(self, qtbot):
        self.qtbot = qtbot

    def event(self, event, timeout: int = 60000):
        return _Waiting(self.qtbot, event, timeout)


class _Waiting:
    def __init__(self, qtbot, event, timeout):
        self.qtbot, self.ev, self.timeout, self.args = qtbot, event, timeout, None

    def _heard(self, *args):
        self.args = args

    def __enter__(self):
        self.ev.connect(self._heard)
        return self

    def __exit__(self, exc_type, *_):
        try:
            if exc_type is None:
                self.qtbot.waitUntil(lambda: self.args is not None, timeout=self.timeout)
        finally:
            self.ev.disconnect(self._heard)
        return False


def open_editor(qtbot, checkpoint, tmp_path: Path, monkeypatch, wait_ms: int = 30000):
    """The real MainWindow on ``checkpoint``, its settings and autosave kept under ``tmp_path`` and no recovery
    offer, shown and waited for until its model has loaded (the caller closes it)."""
    from PySide6.QtCore import QSettings

    from mofusion_gui.main_window import MainWindow
    monkeypatch.setenv("MOFUSION_AUTOSAVE_DIR", str(tmp_path / "autosave"))
    w = MainWindow(checkpoint=checkpoint, threads=1, settings=QSettings(str(tmp_path / "settings.ini"),
                   QSettings.Format.IniFormat), autosave_dir=tmp_path / "autosave", offer_recovery=False)
    qtbot.addWidget(w)
    w.show()
    qtbot.waitUntil(lambda: w.model.skeleton is not None, timeout=wait_ms)
    return w
