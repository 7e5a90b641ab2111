"""Crash-recovery autosaves and the pid locks that tell a live session from a dead one."""
from __future__ import annotations

import contextlib
import json
import os
import socket
import sys
from dataclasses import dataclass
from pathlib import Path

from core.io.atomic import WriteError, atomic_write_text
from core.project.archive import load_project, save_project
from core.project.data import PROJECT_SUFFIX, Project, ProjectError
from core.regular_files import open_regular

# --- autosave -----------------------------------------------------------------------------------

def default_autosave_dir() -> Path:
    env = os.environ.get("MOFUSION_AUTOSAVE_DIR")
    if env:
        return Path(env)
    state = os.environ.get("XDG_STATE_HOME") or os.path.join(os.path.expanduser("~"), ".local", "state")
    return Path(state) / "mofusion" / "autosave"


def _proc_stat(pid: int) -> list[str]:
    """Linux: the fields of ``/proc/<pid>/stat`` after the command name (field 3 on), [] where unreadable."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return []
    return stat[stat.rfind(")") + 2:].split()     # the name, in parentheses, may hold spaces


def _process_start_token(pid: int) -> str | None:
    """Linux: the process start time in clock ticks, to tell a reused pid from the original process."""
    fields = _proc_stat(pid)
    return fields[19] if len(fields) > 19 else None


def _process_state(pid: int) -> str | None:
    fields = _proc_stat(pid)
    return fields[0] if fields else None


def _pid_running(pid: int) -> bool:
    if pid <= 0:
        return False
    if sys.platform == "win32":
        import ctypes
        kernel32 = ctypes.windll.kernel32
        handle = kernel32.OpenProcess(0x1000, False, pid)  # PROCESS_QUERY_LIMITED_INFORMATION
        if not handle:
            return False
        try:
            code = ctypes.c_ulong()
            return bool(kernel32.GetExitCodeProcess(handle, ctypes.byref(code))) and code.value == 259
        finally:
            kernel32.CloseHandle(handle)
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OSError:
        return False
    return _process_state(pid) not in ("Z", "X")    # a killed child not yet reaped is a zombie: dead


@dataclass(frozen=True)
class AutosaveEntry:
    """A recoverable autosave: left by a session that did not exit cleanly, or ``kept`` by one that closed
    with unsaved work."""

    id: str
    path: Path
    saved_at: float             # modification time, seconds since the epoch
    pid: int | None             # the process that wrote it, if known
    label: str | None = None    # what the work is, as its session named it (e.g. "dance.mofusion")
    project_path: str | None = None     # the project file the work belongs to, if it had one
    kept: bool = False          # kept by a clean exit (True) or left behind by a crash (False)


class AutosaveStore:
    """Crash-recovery copies of open projects, one file per project id.

    Each ``<id>.lock`` names the process that owns the autosave and what the work is (``label``,
    ``project_path``); a clean exit drops the autosaves of saved work and marks those of unsaved work as kept,
    so the next launch can tell unsaved work that was kept from a crash."""

    def __init__(self, folder: str | os.PathLike | None = None):
        self.folder = Path(folder) if folder is not None else default_autosave_dir()
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise ProjectError(f"cannot create the autosave folder {self.folder}: {e.strerror or e}") from None
        self._locked: dict[str, dict] = {}      # autosaves this session owns -> what their work is
        self._lock_info = {"pid": os.getpid(), "host": socket.gethostname(),
                           "start": _process_start_token(os.getpid())}

    def path(self, project_id: str) -> Path:
        if not project_id or any(c in project_id for c in "/\\:") or project_id.startswith("."):
            raise ProjectError(f"{project_id!r} is not a valid project id")
        return self.folder / f"{project_id}{PROJECT_SUFFIX}"

    def _lock_path(self, project_id: str) -> Path:
        return self.folder / f"{project_id}.lock"

    def _write_lock(self, project_id: str, info: dict) -> None:
        try:
            atomic_write_text(self._lock_path(project_id), json.dumps(info))
        except OSError as e:
            raise ProjectError(str(e) if isinstance(e, WriteError) else
                               f"cannot write the autosave lock in {self.folder}: {e.strerror or e}") from e

    def _own(self, project_id: str, about: dict) -> None:
        if self._locked.get(project_id) != about:
            self._write_lock(project_id, {**self._lock_info, **about})
            self._locked[project_id] = about

    def write(self, project: Project, label: str | None = None, project_path: str | None = None) -> Path:
        """Autosave ``project`` atomically (no backup copy) and mark it as owned by this process; ``label``
        says what the work is (the next launch names it), ``project_path`` the project file it belongs to."""
        target = self.path(project.id)
        self._own(project.id, {"label": label, "project_path": project_path})
        return save_project(project, target, backup=False)

    def adopt(self, entry: AutosaveEntry) -> None:
        """Own a recovered autosave: this session's clean exit then drops or keeps it like its own."""
        self._own(entry.id, {"label": entry.label, "project_path": entry.project_path})

    def _read_lock(self, project_id: str) -> dict | None:
        try:
            with open_regular(self._lock_path(project_id), "the lock", ProjectError) as f:
                info = json.loads(f.read(4096))     # a lock is a few dozen bytes: read no more than this
        except (OSError, ValueError, RecursionError):
            return None
        return info if isinstance(info, dict) else None

    def _owner_alive(self, info: dict | None) -> tuple[bool, int | None]:
        try:
            pid = int(info["pid"])
        except (KeyError, TypeError, ValueError):
            return False, None      # no lock, an unreadable one or a kept one: nobody owns it
        if info.get("host") not in (None, self._lock_info["host"]):
            return True, pid        # another machine's process cannot be checked: leave its files alone
        if pid == os.getpid():
            return True, pid
        if not _pid_running(pid):
            return False, pid
        start = info.get("start")
        if start is not None and _process_start_token(pid) not in (None, start):
            return False, pid       # the pid was reused by an unrelated process
        return True, pid

    def pending(self) -> list[AutosaveEntry]:
        """Autosaves whose session is gone (crashed, killed, or closed keeping unsaved work), newest first."""
        out = []
        for f in self.folder.glob(f"*{PROJECT_SUFFIX}"):
            if f.name.startswith("."):
                continue            # a temporary file of an interrupted write
            pid_ = f.name[: -len(PROJECT_SUFFIX)]
            info = self._read_lock(pid_)
            alive, owner = self._owner_alive(info)
            if alive:
                continue
            info = info or {}
            text = {k: info.get(k) if isinstance(info.get(k), str) else None for k in ("label", "project_path")}
            with contextlib.suppress(OSError):
                out.append(AutosaveEntry(id=pid_, path=f, saved_at=f.stat().st_mtime, pid=owner,
                                         kept=info.get("kept") is True, **text))
        return sorted(out, key=lambda e: e.saved_at, reverse=True)

    def recover(self, project_id: str) -> Project:
        """Load an autosave (raises :class:`ProjectError` if it is damaged)."""
        return load_project(self.path(project_id))

    def discard(self, project_id: str) -> None:
        """Delete an autosave and its lock."""
        for p in (self.path(project_id), self._lock_path(project_id)):
            with contextlib.suppress(FileNotFoundError):
                p.unlink()
        self._locked.pop(project_id, None)

    def close(self, discard: bool = True, keep=()) -> None:
        """A clean exit: the autosaves of ``keep`` (ids of unsaved work) stay, marked as kept, for the next
        launch to offer; the others are dropped (``discard``) or just released."""
        for project_id, about in list(self._locked.items()):
            if project_id in keep and self.path(project_id).is_file():
                with contextlib.suppress(ProjectError):
                    self._write_lock(project_id, {"host": self._lock_info["host"], "kept": True, **about})
            elif discard:
                self.discard(project_id)
            else:
                with contextlib.suppress(FileNotFoundError):
                    self._lock_path(project_id).unlink()
        self._locked.clear()
