"""Keeping a live session: the captured audio as a WAV beside the project, the dance in the project.

:class:`CaptureWav` writes 16-bit mono PCM as it comes and rewrites the header's sizes at every
:meth:`~CaptureWav.flush` (fsynced), so after a crash the file is a valid WAV up to the last flush; the
session flushes every :data:`FLUSH_S` seconds together with a snapshot of the project, which keeps a crash's
loss under a minute. Samples that could not be written (a full disk) stay in memory until a write succeeds:
nothing captured is dropped. :func:`live_project` makes the ordinary :class:`core.project.Project`.
"""
from __future__ import annotations

import errno
import os
import struct
from pathlib import Path

import numpy as np

FLUSH_S = 30.0


class LiveKeepError(OSError):
    """The capture or the project could not be written; the message names the file and why."""


def _why(e: OSError) -> str:
    if e.errno == errno.ENOSPC:
        return "the disk is full"
    if e.errno == errno.EDQUOT:
        return "the disk quota is used up"
    if e.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        return "there is no permission to write there"
    return e.strerror or str(e)


def _header(rate: int, n_samples: int) -> bytes:
    data = 2 * n_samples
    return (b"RIFF" + struct.pack("<I", 36 + data) + b"WAVEfmt " +
            struct.pack("<IHHIIHH", 16, 1, 1, rate, 2 * rate, 2, 16) + b"data" + struct.pack("<I", data))


class CaptureWav:
    """A WAV growing on disk (the device's rate, mono, 16 bit)."""

    def __init__(self, path: str | os.PathLike, rate: int):
        self.path = Path(path)
        self.rate = int(rate)
        self.written = 0                       # samples on disk, in the header as of the last flush
        self._pending: list[np.ndarray] = []   # int16 blocks not yet written
        try:
            self._f = open(self.path, "wb")
            self._f.write(_header(self.rate, 0))
        except OSError as e:
            raise LiveKeepError(e.errno, f"cannot write the capture {self.path}: {_why(e)}") from None

    @property
    def pending_samples(self) -> int:
        return sum(b.size for b in self._pending)

    def add(self, block: np.ndarray) -> None:
        """Queue float samples (-1..1) to be written at the next flush."""
        x = np.clip(np.asarray(block, dtype=np.float32), -1.0, 1.0)
        self._pending.append((x * 32767.0).astype("<i2"))

    def flush(self) -> None:
        """Write what is queued and the header; a failure keeps the unwritten samples queued and raises
        :class:`LiveKeepError` naming the file and the reason."""
        try:
            while self._pending:
                b = self._pending[0]
                self._f.seek(44 + 2 * self.written)
                self._f.write(b.tobytes())
                self._f.flush()
                self.written += b.size
                self._pending.pop(0)
            self._f.seek(0)
            self._f.write(_header(self.rate, self.written))
            self._f.flush()
            os.fsync(self._f.fileno())
        except OSError as e:
            raise LiveKeepError(e.errno, f"the capture {self.path} could not be written: {_why(e)} "
                                f"({self.written / self.rate:.1f} s are on disk, the rest is kept in memory)") from None

    def unwritten(self) -> np.ndarray:
        return np.concatenate(self._pending) if self._pending else np.zeros(0, "<i2")

    def close(self) -> None:
        try:
            self._f.close()
        except OSError:
            pass


def live_project(motion: np.ndarray, pipe, wav: Path, duration: float, style: str, settings, info: dict,
                 final: bool):
    """The session as an ordinary project: the dance, the captured WAV as its song, the settings it was
    generated with (``settings``: :class:`core.editing.settings.GenerationSettings`) and, under
    ``settings["live"]``, what the session measured (the editor ignores the key)."""
    from core.project import AudioRef, ModelRef, Project, file_sha256
    sha = file_sha256(wav) if final and wav.is_file() else None
    d = settings.to_dict()
    d["live"] = info
    return Project(motion=np.asarray(motion, np.float32), fps=pipe.fps, skeleton=pipe.skeleton,
                   audio=AudioRef(path=str(wav.resolve()), sha256=sha, duration=float(duration)),
                   model=ModelRef(checkpoint=str(pipe.path)) if pipe.path else None, seed=int(settings.sampling.seed),
                   settings=d, text_prompt=settings.text)
