"""Every way of launching the app draws the skeleton before torch is imported: the default, --audio,
--checkpoint, --project and a restore of a crashed session's autosave (the worker imports torch only once the
window has drawn its first frame)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from core.testing import make_tiny_checkpoint

pytestmark = pytest.mark.gui
ROOT = Path(__file__).resolve().parents[2]

# Runs the real entry point; at the first render of a skeleton it prints whether torch was imported, and quits.
FIRST_FRAME = """
import sys
from PySide6.QtCore import QTimer
from PySide6.QtWidgets import QApplication, QMessageBox
import mofusion_gui.views.viewport as vpm
QMessageBox.question = staticmethod(lambda *a, **k: QMessageBox.StandardButton.Ignore)
set_skeleton = vpm.SkeletonViewport.set_skeleton
def first(*_):
    if not getattr(vpm, "seen", False):
        vpm.seen = True
        print("FIRST_FRAME torch=" + str("torch" in sys.modules), flush=True)
        QTimer.singleShot(0, QApplication.instance().quit)
def watched(self, skeleton):
    set_skeleton(self, skeleton)         # the next render is the first to draw the skeleton
    self.plotter.renderer.AddObserver("EndEvent", first)
vpm.SkeletonViewport.set_skeleton = watched
from mofusion_gui.app import main
sys.exit(main(sys.argv[1:]))
"""

# Makes a project file, then autosaves and dies as a crash would (SIGKILL), leaving an autosave to restore.
SESSION = """
import os, sys
from PySide6.QtCore import QSettings, QTimer
from PySide6.QtWidgets import QApplication
app = QApplication(sys.argv[:1])
from mofusion_gui.main_window import MainWindow
ckpt, tmp = sys.argv[1], sys.argv[2]
w = MainWindow(checkpoint=ckpt, threads=1, autosave_dir=tmp + "/autosave", offer_recovery=False,
               settings=QSettings(tmp + "/s.ini", QSettings.Format.IniFormat))
w.show()
def generated(_result):
    assert w.projects.save_project_to(tmp + "/dance.mofusion")
    w.editing.pin_keyframe(5)                 # unsaved work, then the autosave a crash leaves behind
    print("AUTOSAVED", w.autosave.autosave(), flush=True)
    os.kill(os.getpid(), 9)
w.generation_applied.connect(generated)
def ready():
    if w.model.skeleton is None:
        return QTimer.singleShot(50, ready)
    w.model.set_settings(w.model.settings.replaced(length_s=1.0, steps=2))
    w.generation.generate()
QTimer.singleShot(50, ready)
sys.exit(app.exec())
"""


def _env(tmp_path):
    return {**os.environ, "MOFUSION_THREADS": "1", "PYTHONPATH": str(ROOT), "HOME": str(tmp_path / "home"),
            "XDG_CONFIG_HOME": str(tmp_path / "cfg"), "MOFUSION_AUTOSAVE_DIR": str(tmp_path / "autosave")}


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("launch")
    ckpt = make_tiny_checkpoint(tmp / "ckpt")
    song = tmp / "clicks.wav"
    y = np.zeros(2 * 16000, np.float32)
    y[::8000] = 0.8
    sf.write(song, y, 16000)
    (tmp / "home").mkdir()
    out = subprocess.run([sys.executable, "-c", SESSION, str(ckpt), str(tmp)], capture_output=True, text=True,
                         timeout=300, env=_env(tmp), cwd=ROOT)
    assert out.returncode == -signal.SIGKILL and "AUTOSAVED" in out.stdout, out.stderr[-3000:]
    assert (tmp / "dance.mofusion").exists() and list((tmp / "autosave").glob("*.mofusion"))
    return tmp, ckpt, song


@pytest.mark.parametrize("how", ["default", "audio", "checkpoint", "project", "restore"])
def test_the_skeleton_is_drawn_before_torch_is_imported(session, how):
    tmp, ckpt, song = session
    args = {"default": ["--no-recovery"], "audio": ["--audio", str(song), "--no-recovery"],
            "checkpoint": ["--checkpoint", str(ckpt), "--no-recovery"],
            "project": ["--checkpoint", str(ckpt), "--project", str(tmp / "dance.mofusion"), "--no-recovery"],
            "restore": ["--checkpoint", str(ckpt)]}[how]
    out = subprocess.run([sys.executable, "-c", FIRST_FRAME, *args], capture_output=True, text=True, timeout=300,
                         env=_env(tmp), cwd=ROOT)
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith("FIRST_FRAME")]
    assert out.returncode == 0 and lines, out.stderr[-3000:]
    assert lines[0] == "FIRST_FRAME torch=False"
    if how == "restore":
        assert list((tmp / "autosave").glob("*.mofusion"))          # the crashed session's work was there
