"""Screenshots of the main states of the real window, with the bundled demo model and song, for the docs.

    xvfb-run -a -s "-screen 0 1920x1200x24" python scripts/take_screenshots.py [--out docs/screenshots]
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from PySide6.QtCore import QSettings  # noqa: E402
from PySide6.QtWidgets import QApplication  # noqa: E402

from core.names import DEFAULT_SAMPLER  # noqa: E402
from core.pipeline import demo_checkpoint, demo_song  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=str(ROOT / "docs" / "screenshots"))
    ap.add_argument("--checkpoint", default=str(demo_checkpoint()))
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    app = QApplication([])
    from mofusion_gui.main_window import MainWindow
    tmp = Path(tempfile.mkdtemp())
    w = MainWindow(checkpoint=args.checkpoint, audio=demo_song(), settings=QSettings(str(tmp / "s.ini"),
                   QSettings.Format.IniFormat), autosave_dir=str(tmp / "auto"), offer_recovery=False)
    w.resize(1600, 1000)
    w.show()

    def wait(pred, seconds=300):
        t = time.monotonic()
        while not pred():
            app.processEvents()
            if time.monotonic() - t > seconds:
                raise TimeoutError("the window did not reach the expected state")
            time.sleep(0.01)

    def shot(name):
        t = time.monotonic()
        while time.monotonic() - t < 0.5:
            app.processEvents()
            time.sleep(0.01)
        if hasattr(w.viewport, "render_now"):
            w.viewport.render_now()
        w.grab().save(str(out / name))
        print("saved", out / name)

    wait(lambda: w.model.skeleton is not None and w.model.audio is not None)
    shot("empty.png")
    w.model.set_settings(w.model.settings.replaced(length_s=8.0, steps=20, sampler=DEFAULT_SAMPLER))
    w.generation.generate()
    wait(lambda: w.generation.preview_count >= 5)
    shot("generating.png")
    wait(lambda: w.generation.results_applied >= 1)
    w.attention_panel.set_selection(level="mid")
    w.display.seek(3.0)
    shot("attention.png")
    w.controls.live_resample.setChecked(True)
    done = w.generation.results_applied
    for f in (30, 120, 200):
        w.model.current_frame = f
        w.editing.pin_keyframe()
    wait(lambda: w.generation.results_applied > done)
    w.viewport.set_camera_preset("follow")
    w.display.seek(120 / 30)
    shot("keyframes.png")
    w.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
