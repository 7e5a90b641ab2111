"""Live input in the window: a :class:`core.live.session.LiveSession` started off the GUI thread, its dance shown
on the audio clock, its latency line shown, and the take kept as a project the editor opens.

The session listens and keeps on its own threads (ingest, keep) and generates on the engine's thread with the
editor's Pipeline (one model in memory; the editor's jobs queued meanwhile run after the take); keeping the take
(``finish``) runs on a plain thread of this controller, so the GUI thread never waits for the network or the
disk. The take's frames step the display controller's clock (:meth:`DisplayController.follow_live`, which asks
:meth:`LivePlayer.frame_at` which frame to show: the audio clock decides, never a timer); a :class:`QTimer` here
only reads what the background threads left in plain attributes. What the Live panel shows is the model's
``live_status`` (``core.editing.live_status.LiveStatus``), which the panel follows.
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
from .display import DisplayController
from .songs import AUDIO_FILTER

WATCH_MS = 50                # the session's state (started, ended, kept) is looked at this often
STATS_S = 0.25               # the latency line is refreshed this often
DRAIN_S = 10.0               # after the recording ends, the frames still being made are shown for at most this


class LiveController(QObject):
    def __init__(self, model: EditorModel, display: DisplayController, panel: LivePanel, playback, open_project,
                 service, parent=None):
        super().__init__(parent)
        self.service = service                    # the InferenceService: the take runs on its engine's Pipeline
        self.model = model
        self.display = display                    # the one clock: the take's frames step it
        self.panel = panel                        # its signals, and the file dialog's parent
        self.playback = playback
        self.open_project = open_project          # path -> bool (the projects controller's)
        self.out_dir: Path | None = None          # where takes are kept (None: Documents/MoFusion live)
        self.options: dict = {}                   # LiveOptions fields for the next session (tests: a small window)
        self.session = None
        self.result = None                        # the LiveResult of the last session
        self._state = "idle"                      # idle, starting, live, finishing
        self._worker_error: str | None = None     # set by the background thread
        self._finished = None                     # a LiveResult, set by the background thread
        self._drain_until = 0.0
        self._stats_at = 0.0
        self._timer = QTimer(self)
        self._timer.setInterval(WATCH_MS)
        self._timer.timeout.connect(self._tick)
        panel.start_clicked.connect(self.start)
        panel.stop_clicked.connect(self.stop)
        panel.file_wanted.connect(self.choose_file)
        panel.refresh_clicked.connect(self.refresh_inputs)
        panel.open_clicked.connect(self.open_take)
        panel.input_chosen.connect(lambda name: self._say(input=name))

    @property
    def running(self) -> bool:
        return self._state != "idle"

    @property
    def drawn(self) -> list[int]:
        """The frame indices of the take shown, in order (the display controller's clock stepped on them)."""
        return self.display.live_drawn

    def _say(self, **changes) -> None:
        """What the Live panel shows, changed (``EditorModel.live_status``)."""
        self.model.set_live_status(self.model.live_status.replaced(**changes))

    # --- inputs ---------------------------------------------------------------------------------------
    def refresh_inputs(self) -> None:
        """List the recording inputs again; the files offered stay offered."""
        from core.live.inputs import LiveInputError, list_inputs
        files = tuple(i for i in self.model.live_status.inputs if i[1].startswith("file:"))
        try:
            inputs = list_inputs()
        except LiveInputError as e:
            self._say(inputs=files, level="warning", message=f"{e}. A file can still be played in real time.")
            return
        self._say(inputs=tuple((f"{i.name} ({i.description})", i.name) for i in inputs) + files)
        if not inputs:
            self._say(level="warning", message="No recording input was found; a file can be played in real time.")

    def choose_file(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self.panel, "Play a file in real time", "", AUDIO_FILTER)
        if path:
            self.model.set_live_status(self.model.live_status.offering(f"File: {Path(path).name}", f"file:{path}"))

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
            self._say(level="error", message="Could not start: no model is loaded yet.")
            return
        self.playback.pause()
        self.session, self.result, self._finished, self._worker_error = None, None, None, None
        self._state = "starting"
        self._say(state="starting", line="Starting: loading the model…", stats="latency —", level="info",
                  message="", take=None, input=name)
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
        self.display.follow_live(None)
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
                self._say(state="idle", line="", level="error", message=f"Could not start: {self._worker_error}")
            elif self.session is not None:
                self._state = "live"
                name = self.session.source.name
                shown = f"the file {Path(name[5:]).name}" if name.startswith("file:") else name
                self._say(state="live", line=f"Live: listening to {shown}")
                self.display.follow_live(self.session.player.frame_at)      # the take's frames step the clock
            return
        s = self.session
        if s is None:
            return
        if now - self._stats_at >= STATS_S:
            self._stats_at = now
            self._say(stats=s.player.stats().line())
        if self._state == "live" and not s.recording:
            # the recording has ended (Stop, the input's end or a failure): show what is still being made
            if not s.generated:
                self._drain_until = now + DRAIN_S
            elif s.player.shown >= s.player.n_frames - 1 or now >= self._drain_until:
                self._state = "finishing"
                self._say(state="finishing", line="Keeping the take…")
                threading.Thread(target=self._finish, args=(s,), name="live-finish", daemon=True).start()
        elif self._state == "finishing" and self._finished is not None:
            self._done(self._finished)

    def _done(self, result) -> None:
        self._state = "idle"
        self._timer.stop()
        self.display.follow_live(None)           # the motion again
        self.result = result
        self.session = None                      # the take is kept on disk: its buffers go (bench/memory.py: 34 MB)
        lines = [f"note: {n}" for n in result.notes]
        if result.project is not None:
            lines.insert(0, f"Kept {result.project} ({result.stats.frames} frames) with its audio beside it.")
        level = "info"
        if result.error:
            lines.append(f"Error: {result.error}")
            level = "error"
        self._say(state="idle", line="", stats=result.stats.line(), level=level, message="\n".join(lines),
                  take=None if result.project is None else str(result.project))

    def open_take(self) -> bool:
        if self.result is None or self.result.project is None:
            return False
        return self.open_project(str(self.result.project))
