"""Where the file dialogs open: the folder of the last file the user opened or wrote, never the app's bundled
assets (the demo song's folder is inside the installed package)."""
from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip("PySide6")
from PySide6.QtCore import QSettings  # noqa: E402

from core.paths import demo_song  # noqa: E402
from mofusion_gui.controllers.recent import RecentFiles  # noqa: E402


def test_the_dialogs_open_where_the_users_files_are_not_in_the_bundled_assets(tmp_path):
    recent = RecentFiles(QSettings(str(tmp_path / "s.ini"), QSettings.Format.IniFormat))
    assert recent.last_dir() == str(Path.home())
    recent.add_recent(str(tmp_path / "songs" / "mine.wav"))
    recent.add_recent(str(demo_song()))                        # the launch opens the demo song last
    assert recent.last_dir("dance.bvh") == str((tmp_path / "songs" / "dance.bvh").resolve())
    only_demo = RecentFiles(QSettings(str(tmp_path / "t.ini"), QSettings.Format.IniFormat))
    only_demo.add_recent(str(demo_song()))
    assert only_demo.last_dir("dance.bvh") == str(Path.home() / "dance.bvh")
