"""Atomic file writes: a file on disk is always either the old complete version or the new complete one.

The recipe: write a temporary file in the *same folder* (so the final rename never crosses file
systems), flush and fsync it, ``os.replace`` it over the target, then fsync the folder so the rename
itself survives a power cut. If anything fails before the rename, the temporary file is removed and
the target is untouched.

A write that fails for a reason of the disk or the folder (full disk, quota, read-only folder, no
permission, I/O error) raises :class:`WriteError`, an ``OSError`` (``errno`` kept) whose message names the
file, says why in words and that the previous version is unchanged.
"""
from __future__ import annotations

import contextlib
import errno
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO

_REASONS = {
    errno.ENOSPC: "the disk is full",
    errno.EDQUOT: "the disk quota is used up",
    errno.EROFS: "the folder is on a read-only file system",
    errno.EACCES: "permission denied (the folder is read-only or not yours)",
    errno.EPERM: "the operation is not permitted (the folder is read-only or not yours)",
    errno.EFBIG: "the file is too large for the file system",
    errno.EIO: "the disk reported an input/output error",
}


class WriteError(OSError):
    """Saving ``target`` failed for a reason of the disk or the folder; the previous file is untouched."""

    def __init__(self, target: Path, cause: OSError):
        super().__init__(cause.errno, cause.strerror or str(cause), str(target))
        self.target = Path(target)
        why = _REASONS.get(cause.errno)
        detail = cause.strerror or str(cause)
        self.reason = f"{why} ({detail})" if why else detail
        self.kept = self.target.exists()
        self.message = (f"cannot save {self.target}: {self.reason}; "
                        + ("the previous version is unchanged" if self.kept else "nothing was written"))

    def __str__(self) -> str:
        return self.message


def _write_error(target: Path, temp: Path | None, e: OSError) -> OSError:
    """``e`` as a :class:`WriteError` when it concerns the write itself (no file named, or the temporary
    file or the target), else unchanged (e.g. an input the caller's code failed to read)."""
    if isinstance(e, WriteError):
        return e
    mine = {None, str(target), str(target.parent)} | ({str(temp)} if temp is not None else set())
    if e.filename is None or str(e.filename) in mine or str(e.filename).startswith(str(target.parent / ".")):
        return WriteError(target, e)
    return e


def _fsync_dir(folder: Path) -> None:
    # Directory fsync makes the rename durable; not every platform allows opening a folder (Windows).
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def temp_path_beside(path: str | os.PathLike, suffix: str | None = None) -> Path:
    """A fresh, unused temporary file name in the folder of ``path`` (the file is created empty).

    ``suffix`` defaults to the target's own suffix, so tools that pick a format by extension
    (ffmpeg) see the right one.
    """
    target = Path(path)
    fd, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=f".tmp{target.suffix}" if suffix is None else suffix,
                                dir=target.parent)
    os.close(fd)
    return Path(name)


def commit_temp(temp: str | os.PathLike, path: str | os.PathLike, backup: str | os.PathLike | None = None) -> None:
    """fsync ``temp`` and move it over ``path``; the previous ``path`` (if any) becomes ``backup``.

    The backup is made as a hard link (or a copy where links are impossible) *before* the final
    rename, so at every instant ``path`` exists and is complete.
    """
    temp, target = Path(temp), Path(path)
    with open(temp, "rb+") as f:
        os.fsync(f.fileno())
    if backup is not None and target.exists():
        bak = Path(backup)
        bak_temp = temp_path_beside(bak)
        try:
            os.unlink(bak_temp)
            try:
                os.link(target, bak_temp)
            except OSError:
                shutil.copy2(target, bak_temp)
            os.replace(bak_temp, bak)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(bak_temp)
            raise
    # mkstemp makes 0600 files: give the result the mode an ordinary write would (the old file's, else umask)
    try:
        mode = target.stat().st_mode & 0o777
    except FileNotFoundError:
        umask = os.umask(0)
        os.umask(umask)
        mode = 0o666 & ~umask
    os.chmod(temp, mode)
    os.replace(temp, target)
    _fsync_dir(target.parent)


@contextlib.contextmanager
def _temp_then_commit(path: str | os.PathLike, backup: str | os.PathLike | None) -> Iterator[Path]:
    """A temporary path beside ``path`` to write; committed over ``path`` when the block ends, deleted when it
    fails (``path`` and its backup are then left as they were). OS errors become :class:`WriteError`."""
    target = Path(path)
    if not target.parent.is_dir():
        raise FileNotFoundError(f"cannot save {target}: the folder {target.parent} does not exist")
    try:
        temp = temp_path_beside(target)
    except OSError as e:
        raise _write_error(target, None, e) from e
    try:
        yield temp
        commit_temp(temp, target, backup=backup)
    except OSError as e:
        with contextlib.suppress(OSError):
            os.unlink(temp)
        raise _write_error(target, temp, e) from e
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(temp)
        raise


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "wb", backup: str | os.PathLike | None = None,
                 encoding: str | None = None) -> Iterator[IO]:
    """Context manager yielding a file object; on a clean exit the file replaces ``path`` atomically.

    On an exception the temporary file is deleted and ``path`` (and its backup) are left as they were.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_write opens files for writing only ('w' or 'wb'), not {mode!r}")
    with _temp_then_commit(path, backup) as temp, open(temp, mode, encoding=encoding if "b" not in mode else None) as f:
        yield f
        f.flush()
        os.fsync(f.fileno())


def atomic_write_bytes(path: str | os.PathLike, data: bytes, backup: str | os.PathLike | None = None) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_write(path, "wb", backup=backup) as f:
        f.write(data)


def atomic_write_text(path: str | os.PathLike, text: str, backup: str | os.PathLike | None = None) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    atomic_write_bytes(path, text.encode("utf-8"), backup=backup)


def atomic_write_with(path: str | os.PathLike, writer: Callable[[Path], None],
                      backup: str | os.PathLike | None = None) -> None:
    """Let ``writer(temp_path)`` produce the file (e.g. an external program), then commit it atomically."""
    with _temp_then_commit(path, backup) as temp:
        writer(temp)


def atomic_write_many(files: dict[str | os.PathLike, bytes]) -> None:
    """Write several files as one save: every temporary file is written and synced first (where a full disk
    or a read-only folder shows), and only then are they committed in the given order. A failure before the
    commits leaves every previous file as it was."""
    temps: list[tuple[Path, Path]] = []
    try:
        for path, data in files.items():
            target = Path(path)
            try:
                temp = temp_path_beside(target)
            except OSError as e:
                raise _write_error(target, None, e) from e
            temps.append((temp, target))
            try:
                with open(temp, "wb") as f:
                    f.write(data)
                    f.flush()
                    os.fsync(f.fileno())
            except OSError as e:
                raise _write_error(target, temp, e) from e
        for temp, target in temps:
            try:
                commit_temp(temp, target)
            except OSError as e:
                raise _write_error(target, temp, e) from e
    finally:
        for temp, _ in temps:
            with contextlib.suppress(OSError):
                os.unlink(temp)
