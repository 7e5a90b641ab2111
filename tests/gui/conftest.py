"""Fixtures the GUI tests share: a tiny random-init checkpoint, click songs, and the model-event waiter."""
from __future__ import annotations

import pytest
from gui_helpers import EventWaiter, shown, write_clicks

from core.testing import make_tiny_checkpoint


@pytest.fixture(scope="session", autouse=True)
def _settings_of_this_worker(tmp_path_factory):
    """Windows made without their own QSettings write to this worker's folder, never the user's ~/.config."""
    from PySide6.QtCore import QSettings
    folder = str(tmp_path_factory.mktemp("qsettings"))
    for fmt in (QSettings.Format.NativeFormat, QSettings.Format.IniFormat):
        QSettings.setPath(fmt, QSettings.Scope.UserScope, folder)


@pytest.fixture(scope="session")
def tiny_ckpt(tmp_path_factory):
    return make_tiny_checkpoint(tmp_path_factory.mktemp("ckpt"))


@pytest.fixture(scope="session")
def click_wav(tmp_path_factory):
    """Three seconds of clicks at 120 bpm."""
    return write_clicks(tmp_path_factory.mktemp("audio") / "clicks.wav", 3.0)


@pytest.fixture(scope="session")
def click_wav_6s(tmp_path_factory):
    """Six seconds of clicks at 120 bpm (a song longer than the 2 s dances the tests generate)."""
    return write_clicks(tmp_path_factory.mktemp("audio6") / "clicks.wav", 6.0)


@pytest.fixture
def waiter(qtbot):
    return EventWaiter(qtbot)


@pytest.fixture
def timeline(qtbot):
    """A timeline view alone, shown at 800x180."""
    from mofusion_gui.views.timeline import TimelineView
    return shown(qtbot, TimelineView(), 800, 180)
