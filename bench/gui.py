"""Responsiveness of the real editor window (issue: GUI benchmarks). Prints Markdown tables.

    python bench/gui.py [--checkpoint DIR] [--threads 1,2] [--repeat 3] [--seconds 4] [--edits 4]

Without a ``$DISPLAY`` it re-runs itself under ``xvfb-run`` (Xvfb + Mesa llvmpipe: software OpenGL, the worst
case). Each configuration runs in a fresh child process (torch's threads are set once per process) ``--repeat``
times; the tables give medians over the runs. Measured on the real :class:`MainWindow`, viewport 800x600:

- viewport fps, idle and while a generation runs in the worker with previews streaming: *2x playback* =
  silent playback at double speed, *1x playback* = at the song's speed; with smooth playback (the default)
  every 60 Hz playback tick asks for a new pose (between the 30 fps motion's frames), so both measure what
  the GUI sustains up to 60 fps;
- GUI input latency: a 10 ms ``QTimer`` records how late each tick fires (p50 / p95 / max), while idle
  playback and while sampling with playback running;
- a pin edit with live resample on for a 10-second (300-frame) dance, DPM-Solver++ 20 steps with music
  guidance: the debounce (pin -> job submitted), and from the pin edit to the first preview shown and to the
  result applied.

The bundled demo model is used when ``assets/demo_model/`` exists; otherwise pass ``--checkpoint``, or an
untrained checkpoint with the demo config is written to the temp folder (timing depends on the architecture
only). The figures are noisy on a loaded machine: the medians over ``--repeat`` runs are what to quote.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import table

DEMO_MODEL = dict(base_channels=64, channel_mults=(1, 2, 4, 4), kernel_size=5, time_embed_dim=256,
                  context_dim=256, n_heads=4, ff_mult=2, dropout=0.1, window=240)
VIEWPORT = (800, 600)
MOTION_S = 10.0
TICK_MS = 10


def _checkpoint(arg: str | None) -> Path:
    if arg:
        return Path(arg)
    from core.pipeline import demo_checkpoint
    demo = demo_checkpoint()
    if demo.exists():
        return demo
    path = Path(tempfile.gettempdir()) / "mofusion_bench_demo_arch"
    if not (path / "config.json").exists():
        from core.testing import make_tiny_checkpoint
        make_tiny_checkpoint(path, **DEMO_MODEL)
    return path


# --- the child: one configuration, one run ---------------------------------------------------------------
class _Lateness:
    """A 10 ms precise timer; records how late each tick fires (ms)."""

    def __init__(self):
        from PySide6.QtCore import Qt, QTimer
        self.timer = QTimer()
        self.timer.setTimerType(Qt.TimerType.PreciseTimer)
        self.timer.setInterval(TICK_MS)
        self.timer.timeout.connect(self._tick)
        self.late: list[float] = []
        self._last = None

    def start(self):
        self.late, self._last = [], time.perf_counter()
        self.timer.start()

    def stop(self) -> list[float]:
        self.timer.stop()
        return self.late

    def _tick(self):
        now = time.perf_counter()
        self.late.append(max(0.0, (now - self._last) * 1000.0 - TICK_MS))
        self._last = now


def _pct(values, q):
    if not values:
        return float("nan")
    v = sorted(values)
    return v[min(len(v) - 1, int(round(q / 100.0 * (len(v) - 1))))]


def _child(args) -> dict:
    from PySide6.QtCore import QSettings
    from PySide6.QtWidgets import QApplication

    app = QApplication.instance() or QApplication([])   # before the GUI modules (they make key sequences)
    from core.pipeline import demo_song
    from mofusion_gui.main_window import MainWindow

    tmp = Path(tempfile.mkdtemp(prefix="mofusion_bench_gui_"))
    w = MainWindow(checkpoint=args.checkpoint, audio=demo_song(), threads=args.threads,
                   settings=QSettings(str(tmp / "settings.ini"), QSettings.Format.IniFormat),
                   autosave_dir=tmp / "autosave", offer_recovery=False)
    w.show()
    try:
        return _measure(app, w, args)
    finally:
        w.close()
        app.processEvents()
        shutil.rmtree(tmp, ignore_errors=True)


def _measure(app, w, args) -> dict:
    def wait(cond, timeout=90.0):
        t0 = time.perf_counter()
        while not cond():
            app.processEvents()
            time.sleep(0.001)
            if time.perf_counter() - t0 > timeout:
                raise TimeoutError("the window did not get there in time")

    wait(lambda: w.model.skeleton is not None and w.model.audio is not None)
    # notes such as "playing silently" (no sound card under Xvfb) would open the notification strip above
    # the views and change the 3D view's size mid-measurement
    w.playback.notice.disconnect()
    w.notification.hide()
    vp = w.viewport
    for _ in range(5):                         # size the window so that the 3D view is 800x600
        dw, dh = VIEWPORT[0] - vp.width(), VIEWPORT[1] - vp.height()
        if not (dw or dh):
            break
        w.resize(w.width() + dw, w.height() + dh)
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < 0.2:
            app.processEvents()
    s = w.model.settings
    s.length_s, s.sampler, s.steps, s.guidance_music, s.candidates = MOTION_S, "dpmpp", 20, 2.5, 1
    s.live_resample, s.warm_start, s.text = True, False, ""
    w.model.set_settings(s)

    applied = []
    w.generation_applied.connect(lambda r: applied.append((time.perf_counter(), r)))
    w.generation.generate()
    wait(lambda: applied)
    assert w.model.n_frames == int(MOTION_S * w.model.fps)
    out = {"viewport": [vp.width(), vp.height()], "threads": args.threads, "ms_per_step": [], "renders": {}}
    lat = _Lateness()

    def driven(seconds: float, key: str):
        """Play at 2x (silent, wall clock): 60 new poses a second asked of a 30 fps motion; renders per second."""
        changes = []
        count = lambda _f: changes.append(1)
        w.model.playhead_changed.connect(count)
        w.playback.set_speed(2.0)
        r0 = vp.frames_rendered
        w.display.seek(0.0)
        w.playback.play()
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            app.processEvents()
            time.sleep(0.0005)
        dt = time.perf_counter() - t0
        w.playback.pause()
        w.playback.set_speed(1.0)
        w.model.playhead_changed.disconnect(count)
        out["renders"][key] = (vp.frames_rendered - r0) / max(1, len(changes))
        return (vp.frames_rendered - r0) / dt

    def playback(seconds: float):
        r0 = vp.frames_rendered
        w.display.seek(0.0)
        w.playback.play()
        lat.start()
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            app.processEvents()
            time.sleep(0.0005)
        dt = time.perf_counter() - t0
        late = lat.stop()
        w.playback.pause()
        return (vp.frames_rendered - r0) / dt, late

    def keep_sampling():
        # a new whole-motion generation as soon as the last one finished: previews stream throughout
        if not w.service.busy:
            w.generation.generate()

    # idle
    out["idle_driven_fps"] = driven(args.seconds, "idle")
    out["idle_play_fps"], late = playback(args.seconds)
    out["idle_late"] = [_pct(late, 50), _pct(late, 95), max(late)]

    # sampling
    previews = []
    w.service.preview.connect(lambda *a: previews.append(1))
    w.generation.generate()
    wait(lambda: w.service.busy and previews)
    w.generation_applied.connect(keep_sampling)
    out["sampling_driven_fps"] = driven(args.seconds, "sampling")
    out["sampling_play_fps"], late = playback(args.seconds)
    out["sampling_late"] = [_pct(late, 50), _pct(late, 95), max(late)]
    w.generation_applied.disconnect(keep_sampling)
    w.cancel()
    wait(lambda: not w.service.busy)
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < 0.5:
        app.processEvents()

    # pin edit -> live resample
    marks = {}
    w.generation.resample_timer.timeout.connect(lambda: marks.setdefault("submit", time.perf_counter()))
    w.model.preview_changed.connect(lambda: marks.setdefault("preview", time.perf_counter())
                                    if "submit" in marks and w.model.preview is not None else None)
    edits = []
    for k in range(args.edits):
        marks.clear()
        applied.clear()
        w.model.current_frame = 40 + 50 * k
        t0 = time.perf_counter()
        w.editing.pin_keyframe()
        wait(lambda: applied)
        t_final, result = applied[0]
        # everything from the pin edit itself: the debounce is part of what the user waits for
        edits.append([(marks["submit"] - t0) * 1e3, (marks["preview"] - t0) * 1e3, (t_final - t0) * 1e3])
        out["ms_per_step"].append(result.ms_per_step)
        assert result.job.purpose == "resample"
    out["edits"] = edits
    out["viewport_end"] = [vp.width(), vp.height()]
    return out


# --- the parent: runs children, prints tables -------------------------------------------------------------
def _run_child(ckpt: Path, threads: int, args) -> dict:
    cmd = [sys.executable, __file__, "--child", "--checkpoint", str(ckpt), "--threads", str(threads),
           "--seconds", str(args.seconds), "--edits", str(args.edits)]
    env = dict(os.environ)
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900)
    for line in proc.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[len("RESULT "):])
    raise RuntimeError(f"the benchmark child failed (exit {proc.returncode}):\n{proc.stderr[-3000:]}")


def _med(runs, key, i=None):
    vals = [r[key] if i is None else r[key][i] for r in runs]
    return statistics.median(vals)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--checkpoint", default=None, help="checkpoint folder (default: the demo model, else its "
                   "architecture untrained in the temp folder)")
    p.add_argument("--threads", default="1,2", help="torch threads in the worker, comma-separated (default 1,2)")
    p.add_argument("--repeat", type=int, default=3, help="runs per configuration; medians are reported")
    p.add_argument("--seconds", type=float, default=4.0, help="seconds per fps / latency measurement")
    p.add_argument("--edits", type=int, default=4, help="pin edits timed per run")
    p.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args()

    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        xvfb = shutil.which("xvfb-run")
        if xvfb is None:
            print("bench/gui.py needs a display: install xvfb (xvfb-run) or run it in a desktop session",
                  file=sys.stderr)
            return 2
        return subprocess.call([xvfb, "-a", "-s", "-screen 0 1920x1200x24", sys.executable, __file__]
                               + sys.argv[1:])
    if args.child:
        args.threads = int(args.threads)
        print("RESULT " + json.dumps(_child(args)), flush=True)
        return 0

    ckpt = _checkpoint(args.checkpoint)
    import platform
    load = os.getloadavg()[0]
    print(f"# GUI responsiveness\n\ncheckpoint: {ckpt}\nmachine: {platform.machine()}, {os.cpu_count()} cores, "
          f"load average {load:.1f} at start; software OpenGL under Xvfb; medians of {args.repeat} runs\n")
    results = {}
    for n in (int(x) for x in args.threads.split(",")):
        results[n] = [_run_child(ckpt, n, args) for _ in range(args.repeat)]
    vp = next(iter(results.values()))[0]["viewport"]

    print(f"## Viewport frame rate ({vp[0]}x{vp[1]})\n")
    rows = []
    for n, runs in results.items():
        rows.append([n, _med(runs, "idle_driven_fps"), _med(runs, "idle_play_fps"), _med(runs, "sampling_driven_fps"),
                     _med(runs, "sampling_play_fps"),
                     f"{statistics.median(r['renders']['idle'] for r in runs):.2f}"])
    print(table(["torch threads", "idle fps (2x playback)", "idle fps (1x playback)", "sampling fps (2x playback)",
                 "sampling fps (1x playback)", "renders per new pose"], rows))
    print("\ntargets: 50 fps idle, 25 fps while sampling (the playback tick asks for a new pose 60 times a second; "
          "renders per new pose <= 1 means no frame is rendered twice)\n")

    print("## GUI input latency: lateness of a 10 ms timer (ms)\n")
    rows = []
    for n, runs in results.items():
        for what in ("idle", "sampling"):
            rows.append([n, what + (" (1x playback)" if what == "idle" else " + 1x playback"),
                         _med(runs, f"{what}_late", 0), _med(runs, f"{what}_late", 1), _med(runs, f"{what}_late", 2)])
    print(table(["torch threads", "state", "p50", "p95", "max"], rows))
    print("\ntarget: p95 under 100 ms while sampling\n")

    print(f"## Pin edit -> live resample, {int(MOTION_S * 30)} frames, dpmpp-20, music guidance (ms)\n")
    rows = []
    for n, runs in results.items():
        edits = [e for r in runs for e in r["edits"]]
        steps = [s for r in runs for s in r["ms_per_step"]]
        rows.append([n, statistics.median(e[0] for e in edits), statistics.median(e[1] for e in edits),
                     statistics.median(e[2] for e in edits), max(e[2] for e in edits), statistics.median(steps)])
    print(table(["torch threads", "debounce (pin -> submit)", "pin -> first preview", "pin -> final",
                 "worst pin -> final", "ms/step"], rows))
    print("\ntargets: first preview within 200 ms of the pin edit (debounce included), final within 1.5 s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
