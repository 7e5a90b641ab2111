"""A song on screen at once: its name and loading state from the first moment, its waveform within a second.

The worker's song job (decode, beats, rhythm, playback decode) waits behind whatever the worker is doing (at
launch, the model's torch import) and takes seconds itself. Meanwhile :class:`SongLoading` keeps the model's
:class:`~core.editing.song.SongStatus` up to date: "loading" with the song's name as soon as it is chosen, the
stage the worker reports, and a cheap waveform (:func:`core.features.envelope.waveform_envelope`, decoded on a
thread of its own) that the timeline draws until the full song arrives.
"""
from __future__ import annotations

import dataclasses
import logging
import threading
from pathlib import Path

import numpy as np
from PySide6.QtCore import QObject, Signal

from core.editing.model import EditorModel
from core.editing.song import SongStatus

log = logging.getLogger(__name__)


class SongLoading(QObject):
    """The loading song's status on ``model``, for the worker's song job ``job_id`` (the latest one only)."""

    _waveform = Signal(int, object, float)           # job id, envelope, values a second (from the decode thread)

    def __init__(self, model: EditorModel, service, parent: QObject | None = None):
        super().__init__(parent)
        self.model = model
        self.job: int | None = None
        self._threads: list[threading.Thread] = []
        self._waveform.connect(self._on_waveform)     # queued: emitted on the decode thread
        service.audio_stage.connect(self._on_stage)
        service.failed.connect(self._on_failed)

    def started(self, job_id: int, path) -> None:
        """The worker was asked for the song at ``path``: say so at once and draw its waveform soon."""
        self.job = job_id
        self.model.set_song_status(SongStatus("loading", Path(path).name, "decode"))
        t = threading.Thread(target=self._decode, args=(job_id, str(path)), name="mofusion-waveform", daemon=True)
        self._threads = [x for x in self._threads if x.is_alive()] + [t]
        t.start()

    def dropped(self) -> None:
        """The song loading is no longer wanted (a project brings its own)."""
        self.job = None

    def missing(self, path) -> None:
        self.job = None
        self.model.set_song_status(SongStatus("failed", Path(path).name, error="missing"))

    def wait(self, timeout: float = 5.0) -> None:
        """Let the waveform decodes still running end (the window is closing)."""
        for t in self._threads:
            t.join(timeout)

    def _decode(self, job_id: int, path: str) -> None:
        from core.features.envelope import waveform_envelope
        try:
            values, rate = waveform_envelope(path)
        except Exception as e:  # noqa: BLE001 - only a preview: the worker's decode names the problem
            log.info("no early waveform for %s: %s", path, e)
            return
        try:
            self._waveform.emit(job_id, values, rate)
        except RuntimeError:
            pass                        # the window closed while the song was read

    def _current(self, job_id: int) -> bool:
        return job_id == self.job and self.model.song_status.loading

    def _on_waveform(self, job_id: int, values, rate: float) -> None:
        if self._current(job_id) and len(values):
            self.model.set_song_status(dataclasses.replace(self.model.song_status,
                                                           waveform=np.asarray(values), waveform_rate=rate))

    def _on_stage(self, job_id: int, stage: str) -> None:
        if self._current(job_id):
            self.model.set_song_status(dataclasses.replace(self.model.song_status, stage=stage))

    def _on_failed(self, job_id: int, kind: str, message: str) -> None:
        if kind == "audio" and self._current(job_id):
            self.job = None
            self.model.set_song_status(SongStatus("failed", self.model.song_status.name))
