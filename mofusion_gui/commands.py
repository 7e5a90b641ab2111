"""Undo/redo commands. Each holds complete before/after states (immutable, shared by reference), so
undoing a resample restores exactly the motion that was shown before it.

A pin edit and the resample it starts are one step for the user: the resample's motion command merges into
the pin command on top of the stack (Qt's ``id``/``mergeWith``), so one undo takes back the pin and the motion
drawn around it together."""
from __future__ import annotations

from PySide6.QtGui import QUndoCommand

from .project_model import MotionState, Pins, ProjectModel

_PIN_EDIT = 1   # the id shared by a pin command and the resample that may merge into it


class MotionCommand(QUndoCommand):
    """A new motion (a generation, a resample, a re-roll, a chosen or kept candidate)."""

    def __init__(self, model: ProjectModel, before: MotionState, after: MotionState, text: str,
                 resample: bool = False):
        super().__init__(text)
        self._model = model
        self.before = before
        self.after = after
        self.resample = resample   # drawn around the pins: merges into the pin edit that asked for it

    def id(self) -> int:
        return _PIN_EDIT if self.resample else -1

    def redo(self) -> None:
        self._model.restore_motion_state(self.after)

    def undo(self) -> None:
        self._model.restore_motion_state(self.before)


class PinsCommand(QUndoCommand):
    """Adding, removing or clearing pins, and the resample drawn for them once it arrives."""

    def __init__(self, model: ProjectModel, before: Pins, after: Pins, text: str):
        super().__init__(text)
        self._model = model
        self.before = before
        self.after = after
        self.motion: tuple[MotionState, MotionState] | None = None

    def id(self) -> int:
        return _PIN_EDIT

    def mergeWith(self, other: QUndoCommand) -> bool:
        # only the first resample after the pins changed belongs to them; a later one is a step of its own
        if self.motion is not None or not isinstance(other, MotionCommand) or not other.resample:
            return False
        self.motion = (other.before, other.after)
        self.setText(f"{self.text()} and resample")
        return True

    def redo(self) -> None:
        self._model.set_pins(self.after)
        if self.motion is not None:
            self._model.restore_motion_state(self.motion[1])

    def undo(self) -> None:
        if self.motion is not None:
            self._model.restore_motion_state(self.motion[0])
        self._model.set_pins(self.before)
