"""The recent files (songs and projects) kept in the application's settings, and the folder dialogs open in."""
from __future__ import annotations

from pathlib import Path

RECENT_LIMIT = 8


class RecentFiles:
    """The last opened and saved files, newest first, in ``qsettings`` (a ``QSettings``) under
    ``recent_files``; :meth:`last_dir` is where the next file dialog opens."""

    def __init__(self, qsettings):
        self.qsettings = qsettings

    def last_dir(self, name: str = "") -> str:
        """The folder of the last file opened or written, else the home folder; never the app's own bundled
        assets (the demo song's folder is inside the installed package: no place for a user's files)."""
        from core.paths import assets_dir
        bundled = Path(assets_dir()).resolve()
        folder = next((str(Path(f).parent) for f in self.recent_files()
                       if not Path(f).resolve().is_relative_to(bundled)), str(Path.home()))
        return str(Path(folder) / name) if name else folder

    def recent_files(self) -> list[str]:
        value = self.qsettings.value("recent_files", [])
        if isinstance(value, str):
            value = [value]
        return [str(v) for v in (value or [])]

    def add_recent(self, path: str) -> None:
        path = str(Path(path).resolve())
        items = [path] + [p for p in self.recent_files() if p != path]
        self.qsettings.setValue("recent_files", items[:RECENT_LIMIT])

    def fill_recent(self, menu, open_project, open_audio) -> None:
        """Fill ``menu`` with the recent files that still exist: a project opens with ``open_project``, a song
        with ``open_audio``."""
        menu.clear()
        files = [f for f in self.recent_files() if Path(f).exists()]
        if not files:
            menu.addAction("(none)").setEnabled(False)
        for f in files:
            opener = open_project if f.endswith(".mofusion") else open_audio
            menu.addAction(Path(f).name, lambda p=f, o=opener: o(p)).setToolTip(f)
