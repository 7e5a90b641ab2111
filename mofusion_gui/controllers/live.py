"""Live input in the window: a :class:`core.live.session.LiveSession` started off the GUI thread, its dance shown
on the audio clock, its latency line shown, and the take kept as a project the editor opens.

The session listens and keeps on its own threads (ingest, keep) and generates on the engine's thread with the
editor's Pipeline (one model in memory; the editor's jobs queued meanwhile run after the take); keeping the take
(``finish``) runs on a plain thread of this controller, so the GUI thread never waits for the network or the
disk. A :class:`QTimer` on the GUI thread asks :meth:`LivePlayer.frame_at` which frame to show
(the audio clock decides, never the timer) and reads what the background thread left in plain attributes.
"""
from __future__ import annotations

import threading
import time
from datetime import datetime
from pathlib import Path

from PySide6.QtCore import QObject, QStandardPaths, QTimer
from PySide6.QtWidgets import QFileDialog

from core.editing.model import EditorModel

from ..views.live_panel import LivePanel
from .songs import AUDIO_FILTER

TICK_MS = 16                 # the view asks the player for a frame this often (the player skips none)
STATS_S = 0.25               # the latency line is refreshed this often
DRAIN_S = 10.0               # after the recording ends, the frames still being made are shown for at most this


class LiveController(QObject):
    def __init__(self, model: EditorModel, viewport, panel: LivePanel, playback, open_project, service,
                 parent=None):
        super().__init__(parent)
        self.service = service                    # the InferenceService: the take runs on its engine's Pipeline
        self.model = model
        self.viewport = viewport
        self.panel = panel
        self.playback = playback
        self.open_project = open_project          # path -> bool (the projects controller's)
        self.out_dir: Path | None = None          # where takes are kept (None: Documents/MoFusion live)
        self.options: dict = {}                   # LiveOptions fields for the next session (tests: a small window)
        self.session = None
        self.result = None                        # the LiveResult of the last session
        self.drawn: list[int] = []                # the frame indices the viewport was posed with, in order
        self._state = "idle"                      # idle, starting, live, finishing
        self._worker_error: str | None = None     # set by the background thread
        self._finished = None                     # a LiveResult, set by the background thread
        self._drain_until = 0.0
        self._stats_at = 0.0
        self._timer = QTimer(self)
        self._timer.setInterval(TICK_MS)
        self._timer.timeout.connect(self._tick)
        panel.start_clicked.connect(self.start)
        panel.stop_clicked.connect(self.stop)
        panel.file_wanted.connect(self.choose_file)
        panel.refresh_clicked.connect(self.refresh_inputs)
        panel.open_clicked.connect(self.open_take)

    @property
    def running(self) -> bool:
        return self._state != "idle"

    # --- inputs ---------------------------------------------------------------------------------------
    def refresh_inputs(self) -> None:
        from core.live.inputs import LiveInputError, list_inputs
        try:
            inputs = list_inputs()
        except LiveInputError as e:
            self.panel.set_inputs([])
            self.panel.show_message("warning", f"{e}. A file can still be played in real time.")
            return
        self.panel.set_inputs([(f"{i.name} ({i.description})", i.name) for i in inputs])
        if not inputs:
            self.panel.show_message("warning", "No recording input was found; a file can be played in real time.")

    def choose_file(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self.panel, "Play a file in real time", "", AUDIO_FILTER)
        if path:
            self.panel.add_file(path)

    def _take_path(self) -> Path:
        folder = self.out_dir
        if folder is None:
            docs = QStandardPaths.writableLocation(QStandardPaths.StandardLocation.DocumentsLocation)
            folder = Path(docs or Path.home()) / "MoFusion live"
        return Path(folder) / f"live-{datetime.now():%Y%m%d-%H%M%S}.mofusion"

    # --- a session ------------------------------------------------------------------------------------
    def start(self, name: str, style: str = "") -> None:
        if self.running:
            return
        if not self.model.checkpoint_path:
            self.panel.show_message("error", "Could not start: no model is loaded yet.")
            return
        self.playback.pause()
        self.session, self.result, self._finished, self._worker_error = None, None, None, None
        self.drawn = []
        self._state = "starting"
        self.panel.set_take(None)
        self.panel.set_running(True, "Starting: loading the model…")
        self.panel.set_stats("latency —")
        self.panel.show_message("info", "")
        out = self._take_path()
        self.service.run_live(lambda pipe: self._run(pipe, name, style, out))
        self._timer.start()

    def _run(self, pipe, name: str, style: str, out: Path) -> None:   # the engine's thread, with its Pipeline
        from core.live.inputs import LiveInputError, open_input
        from core.live.keep import LiveKeepError
        from core.live.session import LiveOptions, LiveSession, LiveSessionError
        from core.project import ProjectError
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
            source = open_input(name)
            session = LiveSession(pipe, source, out, LiveOptions(style=pipe.checkpoint_config.as_prompt(style),
                                                                 **self.options))
            session.prepare()
            session.start(generate=False)
        except (LiveInputError, LiveSessionError, LiveKeepError, ProjectError, OSError, ValueError) as e:
            self._worker_error = str(e)
            return
        except Exception as e:  # noqa: BLE001 - the panel must say why the take did not start, never hang
            self._worker_error = f"{type(e).__name__}: {e}"
            return
        self.session = session
        session.generate()             # until the recording has ended and its dance is made

    def stop(self) -> None:
        """End the recording; the frames still being made are shown, then the take is kept."""
        if self.session is not None:
            self.session.stop()

    def shutdown(self) -> None:
        """The window closes: end the recording and keep what was captured (without waiting for it)."""
        self._timer.stop()
        if self.session is not None and self._state in ("live", "finishing"):
            self.session.stop()
            if self._state == "live":
                threading.Thread(target=self.session.finish, name="live-finish", daemon=True).start()
        self._state = "idle"

    def _finish(self, session) -> None:                   # the live-finish thread
        self._finished = session.finish()

    def _tick(self) -> None:
        now = time.perf_counter()
        if self._state == "starting":
            if self._worker_error is not None:
                self._state = "idle"
                self._timer.stop()
                self.panel.set_running(False)
                self.panel.show_message("error", f"Could not start: {self._worker_error}")
            elif self.session is not None:
                self._state = "live"
                name = self.session.source.name
                shown = f"the file {Path(name[5:]).name}" if name.startswith("file:") else name
                self.panel.set_running(True, f"Live: listening to {shown}")
            return
        s = self.session
        if s is None:
            return
        self._show_frame(s, now)
        if now - self._stats_at >= STATS_S:
            self._stats_at = now
            self.panel.set_stats(s.player.stats().line())
        if self._state == "live" and not s.recording:
            # the recording has ended (Stop, the input's end or a failure): show what is still being made
            if not s.generated:
                self._drain_until = now + DRAIN_S
            elif s.player.shown >= s.player.n_frames - 1 or now >= self._drain_until:
                self._state = "finishing"
                self.panel.set_running(True, "Keeping the take…")
                threading.Thread(target=self._finish, args=(s,), name="live-finish", daemon=True).start()
        elif self._state == "finishing" and self._finished is not None:
            self._done(self._finished)

    def _show_frame(self, s, now: float) -> None:
        got = s.player.frame_at(now)
        if got is None:
            return
        k, pose = got
        if self.drawn and k == self.drawn[-1]:
            return
        if self.model.skeleton is None:
            return
        self.viewport.set_pose(pose)
        if not self.drawn:
            self.viewport.reframe()
            self.viewport.set_ghosts([])
        self.drawn.append(k)

    def _done(self, result) -> None:
        self._state = "idle"
        self._timer.stop()
        self.result = result
        self.panel.set_running(False)
        self.panel.set_stats(result.stats.line())
        lines = [f"note: {n}" for n in result.notes]
        if result.project is not None:
            lines.insert(0, f"Kept {result.project} ({result.stats.frames} frames) with its audio beside it.")
        level = "info"
        if result.error:
            lines.append(f"Error: {result.error}")
            level = "error"
        self.panel.show_message(level, "\n".join(lines))
        self.panel.set_take(result.project)

    def open_take(self) -> bool:
        if self.result is None or self.result.project is None:
            return False
        return self.open_project(str(self.result.project))
