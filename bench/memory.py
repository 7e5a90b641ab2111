"""What holds the editor's memory. Prints Markdown tables; asserts nothing.

    python bench/memory.py [--checkpoint DIR] [--threads 1] [--short 30] [--short-edits 4] [--long 180]
                           [--long-edits 20] [--candidates 4] [--live 60]

Without a ``$DISPLAY`` it re-runs itself under ``xvfb-run`` (software OpenGL). Every scenario runs in a fresh
child process, so run it with another interpreter (another torch build) to compare builds. Measured:

- **libraries**: the RSS of a fresh interpreter after importing Qt and pyqtgraph, VTK and pyvista, then torch;
- **a session**: the real :class:`MainWindow` on a ``--short``-second dance with ``--short-edits`` pin edits
  (K, live resample) and then one ``--candidates``-way generation, and on a ``--long``-second song with
  ``--long-edits`` edits; after the short session a ``--live``-second live take of the song played as the input
  in real time (File > Live input..., on the engine's one Pipeline). RSS at each stage (the window drawn before torch, the model loaded, the song,
  generation, edits), then what the app's own objects hold (numpy bytes reachable from each part, an array
  shared by two parts counted once, by the first), then the RSS each part gives back when it is let go
  (garbage collected and the heap trimmed), which is what bounding it can save.
"""
from __future__ import annotations

import dataclasses
import gc
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

from _common import table

MB = 2**20


def _rss() -> float:
    import psutil
    return psutil.Process().memory_info().rss / MB


# --- what a part of the app holds ----------------------------------------------------------------------------
def _arrays(obj, depth: int = 8, seen: set | None = None):
    """numpy arrays reachable from ``obj`` through containers, dataclasses and the project's own objects."""
    import numpy as np
    seen = set() if seen is None else seen
    if id(obj) in seen or depth < 0:
        return
    seen.add(id(obj))
    if isinstance(obj, np.ndarray):
        yield obj
        return
    if isinstance(obj, dict):
        items = obj.values()
    elif isinstance(obj, (list, tuple, set, frozenset)):
        items = obj
    elif dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        items = [getattr(obj, f.name, None) for f in dataclasses.fields(obj)]
    elif type(obj).__module__.split(".")[0] in ("core", "mofusion_gui") and hasattr(obj, "__dict__"):
        items = vars(obj).values()
    else:
        return
    for item in items:
        yield from _arrays(item, depth - 1, seen)


def _owner(a):
    import numpy as np
    while isinstance(a.base, np.ndarray):
        a = a.base
    return a


def _held(parts: list[tuple[str, list]]) -> list[tuple[str, float, int]]:
    """``(name, MB, arrays)`` per part; an array reachable from several parts counts for the first."""
    claimed: set[int] = set()
    out = []
    for name, roots in parts:
        nbytes, n = 0, 0
        for a in _arrays(roots):
            o = _owner(a)
            if id(o) not in claimed:
                claimed.add(id(o))
                nbytes += o.nbytes
                n += 1
        out.append((name, nbytes / MB, n))
    return out


def _trimmed_rss() -> float:
    gc.collect()
    from mofusion_gui.worker import _give_back_memory
    _give_back_memory()
    return _rss()


def _undo_states(stack) -> list:
    cmds = [stack.command(i) for i in range(stack.count())]
    return [[getattr(c, k, None) for k in ("before", "after", "motion")] for c in cmds]


def _qimage_bytes(panel) -> int:
    """Bytes of the QImages pyqtgraph rendered for the heatmap's windows."""
    total = 0
    for img in getattr(panel, "_images", []):
        q = getattr(img, "qimage", None)
        if q is not None:
            total += q.sizeInBytes()
    return total


def _parts(w) -> list[tuple[str, list]]:
    md, panel = w.model, w.attention_panel
    engine = w.service._engine
    return [
        ("the motion shown and its preview", [md.motion, md.preview]),
        ("candidates", [md.candidates]),
        (f"undo stack ({w.undo_stack.count()} steps)", _undo_states(w.undo_stack)),
        (f"variation history ({len(md.history)} entries)", [md.history]),
        ("pins", [md.pins]),
        ("attention maps (recorded)", [md.attention]),
        ("attention panel (slices, images)", [getattr(panel, "_cache", {}), getattr(panel, "_windows", []),
                                              [getattr(i, "image", None) for i in getattr(panel, "_images", [])]]),
        ("song: decoded samples, conditioning", [md.audio, getattr(w.playback, "_samples", None)]),
        ("timeline: waveform pyramid", [getattr(w.timeline, "_pyramid", None)]),
        ("worker: the pipeline's arrays", [getattr(engine, "_pipeline", None)]),
    ]


def _drop(w) -> list[tuple[str, float]]:
    """Let go of each part in turn; the RSS each one gave back (MB)."""
    md = w.model
    live = getattr(w, "live", None)
    steps = [
        ("the live take (its session and result)",
         lambda: live is not None and (setattr(live, "session", None), setattr(live, "result", None))),
        ("undo stack", lambda: w.undo_stack.clear()),
        ("variation history", lambda: md.replace_history([])),
        ("attention maps and the heatmap", lambda: md.set_attention(None)),
        ("candidates", lambda: md.restore_motion_state(type(md.motion_state())(md.motion))),
        ("song and waveform", lambda: md.set_audio(None)),
    ]
    untrimmed = _rss()
    before = _trimmed_rss()
    out = [("nothing: the heap's free pages handed back (malloc_trim)", untrimmed - before)]
    for name, fn in steps:
        fn()
        w.app_settle(0.3)
        after = _trimmed_rss()
        out.append((name, before - after))
        before = after
    return out


def _torch_weights_mb(w) -> float:
    pipe = getattr(w.service._engine, "_pipeline", None)
    if pipe is None:
        return float("nan")
    model = pipe.model
    return sum(t.numel() * t.element_size() for t in list(model.parameters()) + list(model.buffers())) / MB


# --- children ----------------------------------------------------------------------------------------------
def _child_libraries(args) -> dict:
    out = {"python": _rss()}
    from PySide6.QtWidgets import QApplication
    app = QApplication.instance() or QApplication([])
    import pyqtgraph  # noqa: F401
    out["Qt and pyqtgraph"] = _rss()
    import pyvista  # noqa: F401
    import pyvistaqt  # noqa: F401
    out["VTK and pyvista"] = _rss()
    import torch
    out["torch"] = _rss()
    out["torch_version"] = torch.__version__
    del app
    return out


def _child_session(args) -> dict:
    from gui import _edits, _generate, _settle, _song, _waiter, _window
    seconds, n_edits = (args.long, args.long_edits) if args.child == "long" else (args.short, args.short_edits)
    stages = [("interpreter and the benchmark's imports", _rss())]
    import pyqtgraph  # noqa: F401
    import pyvista  # noqa: F401
    from PySide6.QtWidgets import QApplication
    app = QApplication.instance() or QApplication([])
    import mofusion_gui.main_window  # noqa: F401
    stages.append(("Qt, pyqtgraph, VTK and the app's modules imported", _rss()))
    app, w, tmp = _window(args, _song(seconds))
    w.app_settle = lambda s: _settle(app, s)
    wait = _waiter(app)
    try:
        wait(lambda: w.viewport.frames_rendered > 0)
        stages.append(("window drawn with the skeleton" + (" (torch already imported)" if "torch" in sys.modules
                                                            else ", torch not imported"), _rss()))
        wait(lambda: w.model.skeleton is not None and w.model.audio is not None)
        _settle(app, 1.0)
        import torch
        stages.append(("model and song loaded", _rss()))
        applied = _generate(w, wait, seconds)
        _settle(app, 0.5)
        stages.append((f"{seconds:.0f} s dance generated", _rss()))
        applied.clear()
        _edits(w, app, wait, applied, n_edits, max(1.0, (seconds - 4.0) / max(1, n_edits)))
        _settle(app, 0.5)
        stages.append((f"after {n_edits} pin edits", _rss()))
        if args.candidates > 1 and args.child == "short":
            applied.clear()
            w.model.set_settings(w.model.settings.replaced(candidates=args.candidates))
            w.generation.generate()
            wait(lambda: applied)
            _settle(app, 0.5)
            stages.append((f"after a {args.candidates}-candidate generation", _rss()))
        live_line = None
        if args.live > 0 and args.child == "short":
            # a live take of a song played as the input in real time, on the engine's Pipeline and thread
            w.live.out_dir = Path(tmp) / "live"
            w.live.start(f"file:{_song(args.live)}")
            wait(lambda: w.live.session is not None or w.live._state == "idle", timeout=120)
            stages.append(("live take running", _rss()))
            wait(lambda: w.live._state == "idle", timeout=args.live + 240)
            _settle(app, 0.5)
            taken = w.live.result.stats.frames if w.live.result is not None else 0
            stages.append((f"after a {args.live:.0f} s live take ({taken} frames kept)", _rss()))
            # the take's latency as the window's live panel shows it: sound heard to the frame drawn for it
            live_line = (w.live.result.stats.line() if w.live.result is not None else "no take kept") + \
                f"; {len(w.display.live_drawn)} frames drawn (load average {os.getloadavg()[0]:.2f} at its end)"
        applied.clear()                    # the benchmark's own hold on the last result
        held = _held(_parts(w))
        qimg = _qimage_bytes(w.attention_panel) / MB
        weights = _torch_weights_mb(w)
        peak = _peak_mb()
        helper = _helper_mb()
        dropped = _drop(w)
        return {"stages": stages, "live": live_line, "held": held, "qimage_mb": qimg, "weights_mb": weights, "dropped": dropped,
                "peak_mb": peak, "helper_mb": helper, "torch_version": torch.__version__, "seconds": seconds,
                "edits": n_edits}
    finally:
        w.close()
        app.processEvents()
        shutil.rmtree(tmp, ignore_errors=True)


def _helper_mb() -> float | None:
    """RSS of the beat-tracking helper while it waits for another song (it exits when idle), else None."""
    try:
        from mofusion_gui.song_analysis import helper_pid
    except ImportError:
        return None
    pid = helper_pid()
    if pid is None:
        return None
    import psutil
    return psutil.Process(pid).memory_info().rss / MB


def _peak_mb() -> float:
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


# --- the parent ------------------------------------------------------------------------------------------------
def _run_child(kind: str, args) -> dict:
    cmd = [sys.executable, __file__, "--child", kind, "--checkpoint", str(args.checkpoint),
           "--threads", str(args.threads), "--short", str(args.short), "--short-edits", str(args.short_edits),
           "--long", str(args.long), "--long-edits", str(args.long_edits), "--candidates", str(args.candidates),
           "--live", str(args.live)]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=dict(os.environ), timeout=3600)
    for line in proc.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[len("RESULT "):])
    raise RuntimeError(f"the benchmark child {kind} failed (exit {proc.returncode}):\n{proc.stderr[-3000:]}")


def main() -> int:
    from gui import base_parser, rerun_under_xvfb
    p = base_parser(__doc__)
    p.add_argument("--short", type=float, default=30.0, help="seconds of the short dance (0: skip it)")
    p.add_argument("--short-edits", type=int, default=4, help="pin edits on the short dance")
    p.add_argument("--long", type=float, default=180.0, help="seconds of the long song (0: skip it)")
    p.add_argument("--long-edits", type=int, default=20, help="pin edits on the long dance")
    p.add_argument("--candidates", type=int, default=4, help="candidates of the last generation (1: none)")
    p.add_argument("--live", type=float, default=60.0, help="seconds of a live take after the short session (0: none)")
    args = p.parse_args()
    status = rerun_under_xvfb(__file__)
    if status is not None:
        return status
    if args.child:
        fn = _child_libraries if args.child == "libraries" else _child_session
        print("RESULT " + json.dumps(fn(args)), flush=True)
        return 0
    from gui import _checkpoint
    args.checkpoint = str(_checkpoint(args.checkpoint))

    import platform
    t0 = time.time()
    libs = _run_child("libraries", args)
    print(f"# Memory of MoFusion Studio\n\ncheckpoint: {args.checkpoint}\nmachine: {platform.machine()}, "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at start; torch {libs['torch_version']}; "
          f"software OpenGL under Xvfb; worker torch threads {args.threads}\n")
    print("## Libraries (a fresh interpreter, RSS after each import)\n")
    names = ["python", "Qt and pyqtgraph", "VTK and pyvista", "torch"]
    print(table(["after", "RSS (MB)", "added (MB)"],
                [[n, f"{libs[n]:.0f}", f"{libs[n] - libs[names[max(0, i - 1)]]:.0f}" if i else ""]
                 for i, n in enumerate(names)]))
    sessions = [k for k, s in (("short", args.short), ("long", args.long)) if s > 0]
    for kind in sessions:
        r = _run_child(kind, args)
        print(f"\n## A {r['seconds']:.0f} s dance, {r['edits']} pin edits"
              + (f", then {args.candidates} candidates" if args.candidates > 1 and kind == "short" else "")
              + (f", then a {args.live:.0f} s live take" if args.live > 0 and kind == "short" else "") + "\n")
        print(table(["stage", "RSS (MB)"], [[name, f"{v:.0f}"] for name, v in r["stages"]]))
        if r.get("live"):
            print(f"\nthe live take through the window: {r['live']}")
        helper = r.get("helper_mb")
        print(f"\npeak RSS {r['peak_mb']:.0f} MB" + ("" if helper is None else
              f"; the beat-tracking helper, a process of its own until it has been idle for two minutes: "
              f"{helper:.0f} MB") + "\n")
        rows = [[name, f"{mb:.1f}", n] for name, mb, n in r["held"]]
        rows.append(["heatmap QImages (pyqtgraph)", f"{r['qimage_mb']:.1f}", ""])
        rows.append(["torch: the model's weights and buffers", f"{r['weights_mb']:.1f}", ""])
        print(table(["part", "held (MB)", "arrays"], rows))
        print()
        print(table(["let go of", "RSS given back (MB)"], [[n, f"{mb:.0f}"] for n, mb in r["dropped"]]))
    print(f"\ntarget: <= 1024 MB after the session; {time.time() - t0:.0f} s in all")
    return 0


if __name__ == "__main__":
    sys.exit(main())
