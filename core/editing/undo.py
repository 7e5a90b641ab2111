"""A Qt-free undo stack: commands hold whole before/after states and apply them to the editing model.

It keeps the habits of Qt's ``QUndoStack`` that the editor relies on: ``push`` applies a command, drops the
undone tail and may *merge* it into the command on top (two commands with the same ``merge_id`` whose
``merge_with`` accepts); the *clean* index marks the state last saved (a merge never happens on it, so the
saved state stays reachable); a limit drops the oldest steps.
"""
from __future__ import annotations

from abc import ABC, abstractmethod

from .events import Event


class UndoCommand(ABC):
    """One undoable step; subclasses define ``redo`` and ``undo``. ``merge_id`` None never merges."""

    merge_id: int | None = None

    def __init__(self, text: str):
        self.text = text

    @abstractmethod
    def redo(self) -> None: ...

    @abstractmethod
    def undo(self) -> None: ...

    def merge_with(self, other: UndoCommand) -> bool:
        """Take ``other`` (pushed just after, applied already) into this command; False keeps both."""
        return False


class UndoStack:
    """Commands ``0 .. count()-1``; those below ``index()`` are applied. ``changed`` fires on every change."""

    def __init__(self, limit: int = 0):
        if limit < 0:
            raise ValueError(f"the undo limit must be 0 (none) or positive, got {limit}")
        self.limit = int(limit)
        self._commands: list[UndoCommand] = []
        self._index = 0
        self._clean: int | None = 0
        self.changed = Event("undo stack changed")

    # --- what is there ------------------------------------------------------------------------------
    def count(self) -> int:
        return len(self._commands)

    def index(self) -> int:
        return self._index

    def command(self, i: int) -> UndoCommand:
        return self._commands[i]

    @property
    def can_undo(self) -> bool:
        return self._index > 0

    @property
    def can_redo(self) -> bool:
        return self._index < len(self._commands)

    @property
    def undo_text(self) -> str:
        return self._commands[self._index - 1].text if self.can_undo else ""

    @property
    def redo_text(self) -> str:
        return self._commands[self._index].text if self.can_redo else ""

    # --- the saved state ----------------------------------------------------------------------------
    @property
    def is_clean(self) -> bool:
        return self._clean == self._index

    def set_clean(self) -> None:
        self._clean = self._index
        self.changed.emit()

    def reset_clean(self) -> None:
        """No state of the stack is saved (work restored from an autosave is in no project file)."""
        self._clean = None
        self.changed.emit()

    # --- changes ------------------------------------------------------------------------------------
    def push(self, command: UndoCommand) -> None:
        command.redo()
        del self._commands[self._index:]
        if self._clean is not None and self._clean > self._index:
            self._clean = None                   # the saved state was undone and is now overwritten
        top = self._commands[-1] if self._commands else None
        if (top is not None and top.merge_id is not None and top.merge_id == command.merge_id
                and self._clean != self._index and top.merge_with(command)):
            self.changed.emit()
            return
        self._commands.append(command)
        self._index = len(self._commands)
        if self.limit and len(self._commands) > self.limit:
            drop = len(self._commands) - self.limit
            del self._commands[:drop]
            self._index -= drop
            self._clean = None if self._clean is None or self._clean < drop else self._clean - drop
        self.changed.emit()

    def undo(self) -> None:
        if self.can_undo:
            self._index -= 1
            self._commands[self._index].undo()
            self.changed.emit()

    def redo(self) -> None:
        if self.can_redo:
            self._commands[self._index].redo()
            self._index += 1
            self.changed.emit()

    def clear(self) -> None:
        """Forget every step; the state shown is the clean one."""
        self._commands.clear()
        self._index = 0
        self._clean = 0
        self.changed.emit()
