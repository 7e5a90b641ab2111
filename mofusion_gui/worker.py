"""One long-lived worker thread that owns the engine (the Pipeline and torch's threads).

:class:`InferenceService` lives on the GUI thread; its :class:`~mofusion_gui.engine.Engine` lives on a single
``QThread`` made once for the application's lifetime. Jobs travel to the engine as queued signals, so they run
one after another in the order given. A new sampling job *supersedes* the one running: the running generator
is closed between two steps (the abort check sits between yields), and queued sampling jobs that were
superseded before they started are skipped without touching torch.

Everything that crosses back to the GUI is a plain numpy copy (:mod:`mofusion_gui.jobs`). Errors arrive as
``failed(job_id, kind, message)``; the thread keeps running. torch's threads default to
``core.device.default_threads`` (the cores not already busy), set once on the engine's thread.
"""
from __future__ import annotations

import logging

from PySide6.QtCore import QObject, QThread, Signal

from .engine import Engine, Tickets, _give_back_memory  # noqa: F401 (bench/memory.py frees the heap through it)
from .jobs import SampleJob

log = logging.getLogger(__name__)


class InferenceService(QObject):
    """The GUI thread's handle on the worker. Signals for superseded sampling jobs are dropped here."""

    checkpoint_loaded = Signal(object)          # CheckpointInfo
    audio_loaded = Signal(int, object)          # job id, AudioData
    audio_stage = Signal(int, str)              # job id, stage of the song's loading (core.editing.song.STAGES)
    started = Signal(int, int)
    preview = Signal(int, object, int, int)
    progress = Signal(int, int, int, float)
    finished = Signal(object)                   # GenerationResult of the newest job
    cancelled = Signal(int)
    failed = Signal(int, str, str)              # job id, job kind, message
    busy_changed = Signal(bool)

    _submit = Signal(int, str, object)

    def __init__(self, parent: QObject | None = None, threads: int | None = None, device: str = "auto"):
        super().__init__(parent)
        self._tickets = Tickets()
        self._kinds: dict[int, str] = {}
        self._running_sample: int | None = None
        self._thread = QThread(self)
        self._thread.setObjectName("mofusion-engine")
        self._engine = Engine(self._tickets, threads, device)
        self._engine.moveToThread(self._thread)
        self._thread.finished.connect(self._engine.deleteLater)
        self._submit.connect(self._engine.run)
        e = self._engine
        e.checkpoint_loaded.connect(self._on_checkpoint)
        e.audio_loaded.connect(self._on_audio)
        e.audio_stage.connect(self.audio_stage)
        e.started.connect(self._on_started)
        e.preview.connect(self._on_preview)
        e.progress.connect(self._on_progress)
        e.finished.connect(self._on_finished)
        e.cancelled.connect(self._on_cancelled)
        e.failed.connect(self._on_failed)
        self._closed = False
        self._thread.start()

    # --- facts -------------------------------------------------------------------------------------
    @property
    def thread(self) -> QThread:
        return self._thread

    @property
    def busy(self) -> bool:
        return self._running_sample is not None

    # --- jobs --------------------------------------------------------------------------------------
    def _send(self, kind: str, payload, sampling: bool) -> int:
        if self._closed:
            raise RuntimeError("the worker has been shut down")
        job_id = self._tickets.new(sampling)
        self._kinds[job_id] = kind
        self._submit.emit(job_id, kind, payload)
        return job_id

    def load_checkpoint(self, path) -> int:
        return self._send("checkpoint", None if path is None else str(path), False)

    def load_audio(self, path) -> int:
        return self._send("audio", str(path), False)

    def submit(self, job: SampleJob) -> int:
        """Queue ``job``; it supersedes every sampling job before it. Returns its id."""
        job_id = self._send("sample", job, True)
        self._set_busy(job_id)
        return job_id

    def run_live(self, run) -> int:
        """Queue a live take: ``run(pipeline)`` runs on the engine's thread with its Pipeline (see ``Engine._live``)."""
        return self._send("live", run, False)

    def cancel(self) -> None:
        """Abort the running sampling job at its next step, and any queued one."""
        self._tickets.supersede_all()

    def shutdown(self, timeout_ms: int = 10000) -> None:
        if self._closed:
            return
        self._closed = True
        self._tickets.supersede_all()
        from .song_analysis import stop_all
        stop_all()                           # a song still being analysed must not hold the thread
        self._thread.quit()
        if not self._thread.wait(timeout_ms):
            log.warning("the engine thread did not stop within %d ms", timeout_ms)

    # --- engine -> GUI -----------------------------------------------------------------------------
    def _set_busy(self, job_id: int | None) -> None:
        was = self.busy
        self._running_sample = job_id
        if was != self.busy:
            self.busy_changed.emit(self.busy)

    def _current(self, job_id: int) -> bool:
        return job_id == self._tickets.latest

    def _on_checkpoint(self, job_id: int, info) -> None:
        self._kinds.pop(job_id, None)
        self.checkpoint_loaded.emit(info)

    def _on_audio(self, job_id: int, audio) -> None:
        self._kinds.pop(job_id, None)
        self.audio_loaded.emit(job_id, audio)

    def _on_started(self, job_id: int, total: int) -> None:
        if self._current(job_id):
            self.started.emit(job_id, total)

    def _on_preview(self, job_id: int, preview, index: int, total: int) -> None:
        if self._current(job_id):
            self.preview.emit(job_id, preview, index, total)

    def _on_progress(self, job_id: int, index: int, total: int, ms: float) -> None:
        if self._current(job_id):
            self.progress.emit(job_id, index, total, ms)

    def _on_finished(self, job_id: int, result) -> None:
        self._kinds.pop(job_id, None)
        if self._current(job_id):
            self._set_busy(None)
            self.finished.emit(result)

    def _on_cancelled(self, job_id: int) -> None:
        self._kinds.pop(job_id, None)
        if self._running_sample is not None and self._tickets.stale(self._running_sample):
            self._set_busy(None)     # the newest job was cancelled (no newer job is waiting)
        self.cancelled.emit(job_id)

    def _on_failed(self, job_id: int, message: str) -> None:
        kind = self._kinds.pop(job_id, "job")
        if kind == "sample":
            if not self._current(job_id):
                return               # a superseded job's error no longer matters
            self._set_busy(None)
        self.failed.emit(job_id, kind, message)
