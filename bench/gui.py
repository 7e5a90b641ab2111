"""Responsiveness of the real editor window. Prints Markdown tables (ranges over repeated runs).

    python bench/gui.py [--checkpoint DIR] [--threads 1] [--repeat 2] [--seconds 4] [--edits 4] [--long 180]

Without a ``$DISPLAY`` it re-runs itself under ``xvfb-run`` (Xvfb + Mesa llvmpipe: software OpenGL, the worst
case). Every measurement runs in a fresh child process (torch's threads are set once per process), ``--repeat``
times; the tables give the range (min-max) over the runs. Measured:

- **a bare pyvista loop**: the same kind of skeleton (bones as tubes, joints as spheres, floor and grid, points
  updated in place, one render per frame, no Qt) at 800x600: what this machine's renderer can do, beside
- **the viewport** of the real :class:`MainWindow` at 800x600, idle and while a generation runs in the worker
  with previews streaming (silent playback at 2x: 60 new poses a second asked of a 30 fps motion);
- **input lateness**: how late a 10 ms ``QTimer`` fires (p50 / p95), while playing, idle and while sampling;
- **launch**: process start to the window showing the skeleton (``python -m mofusion_gui.app``'s path);
- **a song on screen**: a 3-minute MP3 (``--mp3``, else the demo song looped to 180 s and encoded by ffmpeg):
  given at launch, process start to the window drawn, to its waveform drawn and to its beats drawn; then chosen
  again in the ready window (File > Open song's path), to its waveform and to its beats;
- **pin edits** with live resample (K on a frame, DPM-Solver++ 20 steps, music guidance) on a 30-second and on a
  ``--long``-second dance: from the key press to the first preview shown and to the result applied; only the
  windows around the edit are redrawn;
- **memory**: the app's RSS after a ``--long``-second song generated and edited ``--long-edits`` times.

The bundled demo model is used when ``assets/demo_model/`` exists; otherwise pass ``--checkpoint``. The figures
are noisy on a loaded machine: the load average is printed, and the ranges are what to quote.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import table

from core.names import DEFAULT_SAMPLER

VIEWPORT = (800, 600)
TICK_MS = 10


def _checkpoint(arg: str | None) -> Path:
    if arg:
        return Path(arg)
    from core.paths import demo_checkpoint
    return demo_checkpoint()


def _mp3(seconds: float = 180.0) -> Path:
    """A ``seconds``-long MP3 of the demo song looped (in the temp folder; ffmpeg from imageio-ffmpeg)."""
    out = Path(tempfile.gettempdir()) / f"mofusion_bench_song_{int(seconds)}s.mp3"
    if not out.exists():
        from core.features.audio import _ffmpeg_exe
        subprocess.run([_ffmpeg_exe(), "-v", "error", "-y", "-i", str(_song(seconds)), "-b:a", "192k", str(out)],
                       check=True)
    return out


def _song(seconds: float) -> Path:
    """The demo song, looped to ``seconds`` when longer (a WAV in the temp folder)."""
    from core.paths import demo_song
    song = demo_song()
    if seconds <= 30.0:
        return song
    import numpy as np
    import soundfile as sf
    out = Path(tempfile.gettempdir()) / f"mofusion_bench_song_{int(seconds)}s.wav"
    if not out.exists():
        y, sr = sf.read(song, dtype="float32", always_2d=False)
        y = y.mean(axis=1) if y.ndim == 2 else y
        reps = int(np.ceil(seconds * sr / len(y)))
        sf.write(out, np.tile(y, reps)[: int(seconds * sr)], sr)
    return out


# --- children ----------------------------------------------------------------------------------------------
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


def _bare(args) -> dict:
    """A bare pyvista render loop of the same kind of skeleton, no Qt."""
    import numpy as np
    import pyvista as pv

    from core.skeleton import SMPL22
    from core.testing import rest_pose
    pose = rest_pose().astype(np.float64)
    bones = [(p, j) for j, p in enumerate(SMPL22.parents) if p >= 0]
    pl = pv.Plotter(window_size=VIEWPORT)
    pl.disable_anti_aliasing()            # as the app: no multisampling
    pl.add_mesh(pv.Plane(i_size=8, j_size=8, direction=(0, 1, 0)), color="#3a3f47")
    ticks = np.arange(-4, 4.01, 0.5)
    segs = np.array([[(t, 0, -4), (t, 0, 4)] for t in ticks] + [[(-4, 0, t), (4, 0, t)] for t in ticks]).reshape(-1, 3)
    grid = pv.PolyData(segs, lines=np.column_stack([np.full(len(segs) // 2, 2), np.arange(0, len(segs), 2),
                                                      np.arange(1, len(segs), 2)]).ravel())
    pl.add_mesh(grid, color="#5a616b")
    mesh = pv.PolyData(pose.copy(), lines=np.array([(2, a, b) for a, b in bones]).ravel())
    joints = pv.PolyData(pose.copy())
    pl.add_mesh(mesh, color="#e8e8e8", render_lines_as_tubes=True, line_width=10)
    pl.add_mesh(joints, color="#f5f5f5", render_points_as_spheres=True, point_size=14)
    pl.camera.position, pl.camera.focal_point = (2.4, 2.0, 3.6), (0, 0.9, 0)
    pl.show(interactive_update=True, auto_close=False)
    n, t0, c0 = 0, time.perf_counter(), time.process_time()
    while time.perf_counter() - t0 < args.seconds:
        p = pose + np.array([0.3 * np.sin(n / 10.0), 0.0, 0.0])
        mesh.points[:] = p
        joints.points[:] = p
        pl.render()
        n += 1
    fps = n / (time.perf_counter() - t0)
    cpu_ms = (time.process_time() - c0) * 1e3 / max(n, 1)
    pl.close()
    return {"bare_fps": fps, "bare_cpu_ms": cpu_ms}


def _window(args, audio):
    from PySide6.QtCore import QSettings
    from PySide6.QtWidgets import QApplication
    app = QApplication.instance() or QApplication([])   # before the GUI modules (they make key sequences)
    from mofusion_gui.main_window import MainWindow
    tmp = Path(tempfile.mkdtemp(prefix="mofusion_bench_gui_"))
    w = MainWindow(checkpoint=args.checkpoint, audio=audio, threads=args.threads,
                   settings=QSettings(str(tmp / "settings.ini"), QSettings.Format.IniFormat),
                   autosave_dir=tmp / "autosave", offer_recovery=False)
    w.show()
    return app, w, tmp


def _waiter(app):
    def wait(cond, timeout=900.0):
        t0 = time.perf_counter()
        while not cond():
            app.processEvents()
            time.sleep(0.001)
            if time.perf_counter() - t0 > timeout:
                raise TimeoutError("the window did not get there in time")
    return wait


def _settle(app, seconds):
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        app.processEvents()
        time.sleep(0.001)


def _generate(w, wait, seconds: float):
    applied = []
    w.model.set_settings(w.model.settings.replaced(length_s=seconds, sampler=DEFAULT_SAMPLER, steps=20, guidance_music=2.5,
                                                   candidates=1, live_resample=True, warm_start=False, text=""))
    w.generation_applied.connect(lambda r: applied.append((time.perf_counter(), r)))
    w.generation.generate()
    wait(lambda: applied)
    return applied


def _timed_edits(w, app, wait, applied, n_edits: int, spacing_s: float, first_s: float, edit) -> list[list[float]]:
    """``n_edits`` edits made by ``edit()`` at frames ``spacing_s`` apart; per edit: ms from the edit to the
    first preview and to the result, ms per step, seconds redrawn."""
    marks = {}
    w.model.preview_changed.connect(lambda: marks.setdefault("preview", time.perf_counter())
                                    if w.model.preview is not None else None)
    out = []
    for k in range(n_edits):
        applied.clear()
        w.display.seek(min(w.model.duration - 1.0, first_s + spacing_s * k))
        _settle(app, 0.2)
        marks.clear()
        t0 = time.perf_counter()
        edit()
        wait(lambda: applied)
        t_final, result = applied[0]
        assert result.job.edit is not None, "an edit must redraw only its windows"
        out.append([(marks.get("preview", t_final) - t0) * 1e3, (t_final - t0) * 1e3, result.ms_per_step,
                    sum(b - a for a, b in result.regions) / w.model.fps])
    return out


def _edits(w, app, wait, applied, n_edits: int, spacing_s: float) -> list[list[float]]:
    """Keyframe pins through the K action."""
    return _timed_edits(w, app, wait, applied, n_edits, spacing_s, 2.0, w.act_pin.trigger)


def _drags(w, app, wait, applied, n_edits: int, spacing_s: float) -> list[list[float]]:
    """Joint drags (the right wrist moved 10 cm up), timed from the drag's end: the viewport's ``joint_dragged``
    signal, what a mouse release emits."""
    import numpy as np
    wrist = 21

    def drag():
        target = np.array(w.model.motion[w.model.current_frame, wrist], dtype=np.float64) + [0.0, 0.10, 0.0]
        w.viewport.joint_dragged.emit(wrist, target)
    return _timed_edits(w, app, wait, applied, n_edits, spacing_s, 2.5, drag)


def _child_viewport(args) -> dict:
    from core.paths import demo_song
    app, w, tmp = _window(args, demo_song())
    wait = _waiter(app)
    try:
        wait(lambda: w.model.skeleton is not None and w.model.audio is not None)
        w.playback.notice.disconnect()         # "playing silently" notes would resize the 3D view mid-run
        w.notification.hide()
        vp = w.viewport
        for _ in range(5):                     # size the window so that the 3D view is 800x600
            dw, dh = VIEWPORT[0] - vp.width(), VIEWPORT[1] - vp.height()
            if not (dw or dh):
                break
            w.resize(w.width() + dw, w.height() + dh)
            _settle(app, 0.2)
        applied = _generate(w, wait, 30.0)
        out = {"viewport": [vp.width(), vp.height()]}
        lat = _Lateness()

        def play(seconds: float, speed: float):
            w.display.set_speed(speed)
            r0 = vp.frames_rendered
            w.display.seek(0.0)
            w.playback.play()
            lat.start()
            t0, c0 = time.perf_counter(), time.process_time()
            _settle(app, seconds)
            dt, cpu = time.perf_counter() - t0, time.process_time() - c0
            late = lat.stop()
            w.playback.pause()
            w.display.set_speed(1.0)
            frames = vp.frames_rendered - r0
            out["last_cpu_ms"] = cpu * 1e3 / max(frames, 1)
            return frames / dt, late

        out["idle_fps"], late = play(args.seconds, 2.0)
        out["idle_cpu_ms"] = out.pop("last_cpu_ms")
        out["idle_late"] = [_pct(late, 50), _pct(late, 95)]

        def keep_sampling(_r=None):
            if not w.service.busy:
                w.generation.generate()
        previews = []
        w.service.preview.connect(lambda *a: previews.append(1))
        w.generation.generate()
        wait(lambda: w.service.busy and previews)
        w.generation_applied.connect(keep_sampling)
        out["sampling_fps"], late = play(args.seconds, 2.0)
        out.pop("last_cpu_ms")              # the worker's sampling shares the process: not the frame's cost
        out["sampling_late"] = [_pct(late, 50), _pct(late, 95)]
        w.generation_applied.disconnect(keep_sampling)
        w.generation.cancel()
        wait(lambda: not w.service.busy)
        applied.clear()
        _settle(app, 0.5)
        out["edits"] = _edits(w, app, wait, applied, args.edits, 5.0)
        _settle(app, 0.5)
        out["drags"] = _drags(w, app, wait, applied, args.edits, 5.0)
        return out
    finally:
        w.close()
        app.processEvents()
        shutil.rmtree(tmp, ignore_errors=True)


def _child_long(args) -> dict:
    import psutil
    app, w, tmp = _window(args, _song(args.long))
    wait = _waiter(app)
    try:
        wait(lambda: w.model.skeleton is not None and w.model.audio is not None)
        _settle(app, 1.0)
        rss_loaded = psutil.Process().memory_info().rss / 2**20
        t0 = time.perf_counter()
        applied = _generate(w, wait, args.long)
        gen_s = time.perf_counter() - t0
        applied.clear()
        edits = _edits(w, app, wait, applied, args.long_edits, (args.long - 4.0) / max(1, args.long_edits))
        _settle(app, 1.0)
        rss = psutil.Process().memory_info().rss / 2**20
        return {"generate_s": gen_s, "edits": edits, "rss_mb": rss, "rss_loaded_mb": rss_loaded,
                "n_frames": w.model.n_frames}
    finally:
        w.close()
        app.processEvents()
        shutil.rmtree(tmp, ignore_errors=True)


def _child_song(args) -> dict:
    """A 3-minute MP3 given at launch (from this process's start: the window drawn, the waveform drawn, the
    beats drawn), then chosen again in the ready window (from the choice: the waveform, the beats)."""
    import psutil
    start = psutil.Process().create_time()
    mp3 = Path(args.mp3) if args.mp3 else _mp3()
    app, w, tmp = _window(args, mp3)
    wait = _waiter(app)
    tl, md = w.timeline, w.model

    def drawn(cond):
        wait(cond)
        app.processEvents()             # the repaint that shows it
        return time.time()
    stages: dict[str, float] = {}
    md.checkpoint_changed.connect(lambda: stages.setdefault("model loaded", time.time() - start))
    if hasattr(md, "song_status_changed"):     # when each stage of the song's loading began
        md.song_status_changed.connect(lambda: stages.setdefault(md.song_status.stage or md.song_status.state,
                                                                 time.time() - start))
    try:
        out = {"song_s": None, "stages": stages}
        out["window_s"] = drawn(lambda: w.viewport.frames_rendered > 0) - start

        def waveform():
            return tl.pyramid is not None and tl.drawn_points > 0
        out["launch_waveform_s"] = drawn(waveform) - start
        out["launch_beats_s"] = drawn(lambda: md.audio is not None and len(md.beats) > 0) - start
        out["song_s"] = md.audio.duration
        wait(lambda: md.checkpoint is not None)
        out["stages"] = dict(stages)
        _settle(app, 1.0)
        old = md.audio
        t0 = time.time()
        w.songs.open_audio(mp3)
        out["label_at_once"] = w.controls.audio_label.text()
        # the song shown before is let go (or, in a tree that keeps it until the new one is ready, replaced)
        out["chosen_waveform_s"] = drawn(lambda: md.audio is not old and waveform()) - t0
        out["chosen_beats_s"] = drawn(lambda: md.audio is not None and md.audio is not old and len(md.beats) > 0) - t0
        return out
    finally:
        w.close()
        app.processEvents()
        shutil.rmtree(tmp, ignore_errors=True)


def _child_launch(args) -> dict:
    """From this process's start to the window showing the skeleton, through the app's own entry point."""
    import psutil
    start = psutil.Process().create_time()
    from PySide6.QtCore import QTimer
    from PySide6.QtWidgets import QApplication
    app = QApplication.instance() or QApplication([])
    import mofusion_gui.app as entry
    import mofusion_gui.main_window as mw
    seen = {}
    real = mw.MainWindow

    class Watched(real):
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            vp = self.viewport

            def check():
                if getattr(vp, "bones_mesh", None) is not None and vp.frames_rendered > 0 and self.isVisible():
                    seen["skeleton"] = time.time() - start
                    seen["model"] = None
                    self.close()
                    app.quit()
                else:
                    QTimer.singleShot(5, check)
            QTimer.singleShot(0, check)
    mw.MainWindow = Watched
    tmp = Path(tempfile.mkdtemp(prefix="mofusion_bench_launch_"))
    os.environ["MOFUSION_AUTOSAVE_DIR"] = str(tmp)
    try:
        entry.main(["--no-recovery"])
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return {"launch_s": seen.get("skeleton")}


# --- the parent: runs children, prints tables -------------------------------------------------------------
def _run_child(kind: str, ckpt: Path, args) -> dict:
    cmd = [sys.executable, __file__, "--child", kind, "--checkpoint", str(ckpt), "--threads", str(args.threads),
           "--seconds", str(args.seconds), "--edits", str(args.edits), "--long", str(args.long),
           "--long-edits", str(args.long_edits)] + (["--mp3", args.mp3] if args.mp3 else [])
    proc = subprocess.run(cmd, capture_output=True, text=True, env=dict(os.environ), timeout=3600)
    for line in proc.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[len("RESULT "):])
    raise RuntimeError(f"the benchmark child {kind} failed (exit {proc.returncode}):\n{proc.stderr[-3000:]}")


def _rng(values, fmt="{:.0f}") -> str:
    values = [v for v in values if v is not None]
    if not values:
        return "n/a"
    lo, hi = min(values), max(values)
    return fmt.format(lo) if fmt.format(lo) == fmt.format(hi) else f"{fmt.format(lo)}-{fmt.format(hi)}"


def base_parser(doc: str) -> argparse.ArgumentParser:
    """The options every GUI benchmark takes: the checkpoint, the worker's threads, the child's role."""
    p = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    p.add_argument("--checkpoint", default=None, help="checkpoint folder (default: the bundled demo model)")
    p.add_argument("--threads", type=int, default=1, help="torch threads in the worker (the app's default on 2 cores)")
    p.add_argument("--child", default=None, help=argparse.SUPPRESS)
    return p


def rerun_under_xvfb(script: str) -> int | None:
    """Without a display, run ``script`` again under ``xvfb-run`` and return its exit status; else None."""
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return None
    xvfb = shutil.which("xvfb-run")
    if xvfb is None:
        print(f"{Path(script).name} needs a display: install xvfb (xvfb-run) or run it in a desktop session",
              file=sys.stderr)
        return 2
    return subprocess.call([xvfb, "-a", "-s", "-screen 0 1920x1200x24", sys.executable, script] + sys.argv[1:])


def main() -> int:
    p = base_parser(__doc__)
    p.add_argument("--repeat", type=int, default=2, help="runs per measurement; ranges are reported")
    p.add_argument("--seconds", type=float, default=4.0, help="seconds per fps / latency measurement")
    p.add_argument("--edits", type=int, default=4, help="pin edits timed per run on the 30-second dance")
    p.add_argument("--long", type=float, default=180.0, help="seconds of the long dance (0: skip it)")
    p.add_argument("--long-edits", type=int, default=20, help="pin edits on the long dance before RSS is read")
    p.add_argument("--mp3", default=None, help="the 3-minute MP3 of the song measurement (default: the demo "
                                                 "song looped to 180 s)")
    p.add_argument("--only", default="bare,viewport,launch,song,long", help="which measurements to run")
    args = p.parse_args()
    status = rerun_under_xvfb(__file__)
    if status is not None:
        return status
    if args.child:
        fn = {"bare": _bare, "viewport": _child_viewport, "long": _child_long, "launch": _child_launch,
              "song": _child_song}[args.child]
        print("RESULT " + json.dumps(fn(args)), flush=True)
        return 0

    ckpt = _checkpoint(args.checkpoint)
    args.checkpoint = str(ckpt)
    import platform
    only = set(args.only.split(","))
    print(f"# GUI responsiveness\n\ncheckpoint: {ckpt}\nmachine: {platform.machine()}, {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.1f} at start; software OpenGL under Xvfb; worker torch threads "
          f"{args.threads}; ranges over {args.repeat} runs (`python bench/gui.py --repeat {args.repeat}`)\n")
    runs = {k: [] for k in ("bare", "viewport", "launch", "song", "long")}
    for _ in range(args.repeat):                  # interleaved, so a change of load hits every measurement
        for kind in ("bare", "viewport", "launch", "song"):
            if kind in only:
                runs[kind].append(_run_child(kind, ckpt, args))
    if "long" in only and args.long > 0:
        runs["long"] = [_run_child("long", ckpt, args) for _ in range(max(1, args.repeat // 2))]

    if runs["viewport"] or runs["bare"]:
        v = runs["viewport"]
        print("## Viewport frame rate, 800x600, software OpenGL\n")
        b = runs["bare"]
        rows = [["bare pyvista loop (same skeleton, no Qt)", _rng([r["bare_fps"] for r in b]),
                 _rng([r.get("bare_cpu_ms") for r in b], "{:.1f}"), "", ""]]
        if v:
            rows.append(["MoFusion Studio viewport, idle (2x playback)", _rng([r["idle_fps"] for r in v]),
                         _rng([r.get("idle_cpu_ms") for r in v], "{:.1f}"),
                         _rng([r["idle_late"][0] for r in v]), _rng([r["idle_late"][1] for r in v])])
            rows.append(["MoFusion Studio viewport, while sampling (2x playback)", _rng([r["sampling_fps"] for r in v]),
                         "", _rng([r["sampling_late"][0] for r in v]), _rng([r["sampling_late"][1] for r in v])])
        print(table(["what", "fps", "process CPU per frame (ms)", "input lateness p50 (ms)",
                     "input lateness p95 (ms)"], rows))
        print("\nprocess CPU per frame: the CPU time of the whole process (the GUI thread, Mesa's rasteriser threads)"
              " over the frames drawn; a busy machine lowers the frame rate far more than it raises this\n")
        print("\ntargets: >= 60 fps idle, >= 30 fps while sampling, lateness p95 <= 50 ms while sampling\n")
    if runs["launch"] or runs["song"]:
        print("## Launch to a window showing the skeleton, and a song on screen\n")
        rows = []
        if runs["launch"]:
            rows.append(["process start -> skeleton drawn, no song (`mofusion-gui` entry point)",
                         _rng([r["launch_s"] for r in runs["launch"]], "{:.2f}")])
        sg = runs["song"]
        if sg:
            minutes = _rng([r["song_s"] / 60 for r in sg], "{:.1f}")
            for key, what in (("window_s", f"process start -> window drawn, a {minutes}-minute MP3 given"),
                              ("launch_waveform_s", "process start -> its waveform drawn"),
                              ("launch_beats_s", "process start -> its beats drawn (the song ready)"),
                              ("chosen_waveform_s", "the MP3 chosen in the ready window -> its waveform drawn"),
                              ("chosen_beats_s", "the MP3 chosen in the ready window -> its beats drawn")):
                rows.append([what, _rng([r[key] for r in sg], "{:.2f}")])
        print(table(["what", "seconds"], rows))
        if sg:
            print(f"\nthe song field at the moment the MP3 is chosen: \"{sg[-1]['label_at_once']}\"")
            for r in sg:
                st = ", ".join(f"{k} {v:.1f} s" for k, v in r.get("stages", {}).items())
                print(f"\nat launch, from process start, the song's loading stages began: {st or 'n/a'}")
        print("\ntargets: skeleton <= 3 s; a 3-minute MP3's waveform <= 2 s after it is chosen\n")
    rows = []
    if runs["viewport"]:
        e = [x for r in runs["viewport"] for x in r["edits"]]
        rows.append(["30 s", len(e), _rng([x[0] for x in e]), _rng([x[1] for x in e]), _rng([x[3] for x in e], "{:.1f}"),
                     _rng([x[2] for x in e])])
    for r in runs["long"]:
        e = r["edits"]
        rows.append([f"{r['n_frames'] / 30:.0f} s", len(e), _rng([x[0] for x in e]), _rng([x[1] for x in e]),
                     _rng([x[3] for x in e], "{:.1f}"), _rng([x[2] for x in e])])
    if runs["viewport"] and all("drags" in r for r in runs["viewport"]):
        e = [x for r in runs["viewport"] for x in r["drags"]]
        rows.append(["30 s, a joint dragged (from the drag's end)", len(e), _rng([x[0] for x in e]),
                     _rng([x[1] for x in e]), _rng([x[3] for x in e], "{:.1f}"), _rng([x[2] for x in e])])
    if rows:
        print("## Pin edit (K, or a joint dragged) -> live resample of the windows it touches, dpmpp-20, music guidance\n")
        print(table(["dance", "edits", "K -> first preview (ms)", "K -> final (ms)", "seconds redrawn", "ms/step"], rows))
        print("\ntargets: first preview <= 150 ms (200 ms from a drag's end), final <= 1.5 s, whatever the length\n")
    if runs["long"]:
        print("## Memory\n")
        print(table(["what", "generation (s)", "RSS with the model and song loaded (MB)", "RSS after (MB)"],
                    [[f"{r['n_frames'] / 30:.0f} s song generated, then {len(r['edits'])} pin edits",
                      f"{r['generate_s']:.1f}", f"{r.get('rss_loaded_mb', float('nan')):.0f}",
                      f"{r['rss_mb']:.0f}"] for r in runs["long"]]))
        print("\ntarget: <= 1024 MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
