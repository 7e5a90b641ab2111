"""What the screenshot scripts share: their options, the real window on a private settings file, and a wait
that keeps the event loop turning."""
from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path


def screenshot_parser(doc: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    p.add_argument("--out", default="docs/screenshots", help="folder for the PNGs")
    p.add_argument("--tag", default=None, help="suffix of the file names (default: the screen's size)")
    p.add_argument("--threads", type=int, default=1)
    return p


def open_window(args, prefix: str, **kw):
    """(app, window, temporary folder, out folder, tag): the editor shown on the bundled model (or ``kw``)."""
    from PySide6.QtCore import QSettings
    from PySide6.QtWidgets import QApplication
    app = QApplication.instance() or QApplication([])
    from mofusion_gui.main_window import MainWindow
    tmp = Path(tempfile.mkdtemp(prefix=prefix))
    os.environ["MOFUSION_AUTOSAVE_DIR"] = str(tmp)
    w = MainWindow(threads=args.threads, offer_recovery=False,
                   settings=QSettings(str(tmp / "settings.ini"), QSettings.Format.IniFormat), autosave_dir=tmp, **kw)
    w.show()
    screen = app.primaryScreen()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    return app, w, tmp, out, args.tag or f"{screen.size().width()}x{screen.size().height()}"


def wait(app, cond, timeout: float = 600.0) -> None:
    """Turn the event loop until ``cond()`` (a TimeoutError after ``timeout`` seconds)."""
    t0 = time.perf_counter()
    while not cond():
        app.processEvents()
        time.sleep(0.005)
        if time.perf_counter() - t0 > timeout:
            raise TimeoutError("the window did not get there in time")
