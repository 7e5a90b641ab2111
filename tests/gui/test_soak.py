"""Soak: hundreds of pin-edit -> live-resample cycles through the real window, worker and undo stack.

Resident memory must level off after a warm-up (the undo stack is capped, the history is capped, nothing
else may accumulate) and no thread may be left behind, before or after the window closes. Run with ``-s``
to see the figures. A long run: ``pytest --long`` (CI's second pass) runs it.
"""
from __future__ import annotations

import gc
import os
import threading

import numpy as np
import pytest

pytest.importorskip("pytestqt")
psutil = pytest.importorskip("psutil")
from PySide6.QtCore import QSettings  # noqa: E402

from core.testing import make_tiny_checkpoint  # noqa: E402

pytestmark = [pytest.mark.gui, pytest.mark.long]     # minutes: CI's second pass (pytest --long)

CYCLES = int(__import__("os").environ.get("SOAK_CYCLES", 300))
WARMUP = 50
LENGTH_S = 1.0        # 30 frames at the model's 30 fps
WAIT_MS = 30000


# Qt's global thread pool (QThreadPool's threads are named "Thread (pooled)") starts threads for Qt's own work
# and ends each after 30 s idle, so their number at any moment says nothing about a leak; it is bounded by the
# pool's maximum, checked apart.
POOLED = "Thread (pooled)"


def _os_threads(proc) -> tuple[int, int]:
    """(threads not in Qt's pool, threads in it); on systems without /proc every thread counts as the first."""
    try:
        names = []
        for tid in os.listdir("/proc/self/task"):
            with open(f"/proc/self/task/{tid}/comm") as f:
                names.append(f.read().strip())
    except OSError:
        return proc.num_threads(), 0
    pooled = sum(n == POOLED for n in names)
    return len(names) - pooled, pooled


def _resample_once(qtbot, w, frame: int):
    w.model.current_frame = frame
    with qtbot.waitSignal(w.generation_applied, timeout=WAIT_MS) as blocker:
        w.editing.pin_keyframe()                 # pushes the pin command; the (zero) debounce submits the resample
    result = blocker.args[0]
    assert result.job.purpose == "resample"
    return result


def test_edit_resample_cycles_keep_memory_and_threads_flat(qtbot, tmp_path):
    from PySide6.QtCore import QThreadPool

    from mofusion_gui.main_window import UNDO_LIMIT, MainWindow

    ckpt = make_tiny_checkpoint(tmp_path / "ckpt")
    proc = psutil.Process()
    os_threads_before, _ = _os_threads(proc)
    w = MainWindow(checkpoint=ckpt, threads=1, settings=QSettings(str(tmp_path / "settings.ini"),
                   QSettings.Format.IniFormat), autosave_dir=tmp_path / "autosave", offer_recovery=False)
    qtbot.addWidget(w)
    w.resize(760, 520)
    w.show()
    qtbot.waitUntil(lambda: w.model.skeleton is not None, timeout=WAIT_MS)
    w.model.update_settings(length_s=LENGTH_S, steps=2, live_resample=True, candidates=1)
    w.generation.resample_timer.setInterval(0)     # the debounce path, without waiting 150 ms per cycle
    with qtbot.waitSignal(w.generation_applied, timeout=WAIT_MS):
        w.generation.generate()
    n_frames = w.model.n_frames
    assert n_frames == round(LENGTH_S * w.model.fps)

    rss = []
    py_threads = os_threads = None
    for i in range(CYCLES):
        frame = (7 * i) % n_frames
        _resample_once(qtbot, w, frame)
        pinned = w.model.pins.items[-1].values[0]
        # exact to float32 (the untrained tiny model wanders hundreds of metres, where an ulp is 1.5e-5)
        np.testing.assert_allclose(w.model.motion[frame], pinned, rtol=2e-7, atol=1e-5)
        if i % 25 == 24:                 # walk the undo stack back over the last edit and forward again
            after = np.array(w.model.motion, copy=True)
            w.undo_stack.undo()          # the last pin with its resample (one step)
            w.undo_stack.redo()
            np.testing.assert_array_equal(w.model.motion, after)
        if i + 1 == WARMUP:
            qtbot.wait(50)
            gc.collect()
            rss.append(proc.memory_info().rss)
            py_threads, (os_threads, _) = len(threading.enumerate()), _os_threads(proc)
    qtbot.wait(50)
    gc.collect()
    rss.append(proc.memory_info().rss)
    py_threads_end, (os_threads_end, pooled_end) = len(threading.enumerate()), _os_threads(proc)
    growth = 100.0 * (rss[1] - rss[0]) / rss[0]
    undo_count = w.undo_stack.count()

    w.close()
    qtbot.waitUntil(lambda: w.service.thread.isFinished(), timeout=WAIT_MS)
    gc.collect()
    os_threads_closed, _ = _os_threads(proc)
    print(f"\nsoak: {CYCLES} pin-edit/resample cycles of {n_frames} frames; RSS after {WARMUP} cycles "
          f"{rss[0] / 2**20:.1f} MiB, at the end {rss[1] / 2**20:.1f} MiB, growth {growth:+.2f}%; "
          f"undo stack {undo_count} commands (limit {UNDO_LIMIT}); Python threads {py_threads} -> "
          f"{py_threads_end}; OS threads {os_threads} -> {os_threads_end} (before the window "
          f"{os_threads_before}, after closing it {os_threads_closed}; Qt's pool apart: {pooled_end})")
    assert undo_count <= UNDO_LIMIT
    assert growth < 5.0
    assert py_threads_end == py_threads and os_threads_end == os_threads
    assert pooled_end <= QThreadPool.globalInstance().maxThreadCount()
    assert w.service.thread.isFinished() and not w.service.thread.isRunning()
    assert os_threads_closed < os_threads_end        # the engine thread is gone
