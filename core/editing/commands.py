"""The editor's undo commands. Each holds complete before/after states (immutable, shared by reference), so
undoing a resample restores exactly the motion that was shown before it.

A pin edit and the resample it starts are one step for the user: the resample's motion command merges into
the pin command on top of the stack (``merge_id`` / ``merge_with``), so one undo takes back the pin and the
motion drawn around it together."""
from __future__ import annotations

from .model import EditorModel, MotionState
from .pins import Pins
from .tempo import TempoCorrection
from .undo import UndoCommand

PIN_EDIT = 1   # the merge id shared by a pin command and the resample that may merge into it
TEMPO_RUN = 2  # tempo commands of one run of taps


class MotionCommand(UndoCommand):
    """A new motion (a generation, a resample, a re-roll, a chosen or kept candidate, an import)."""

    def __init__(self, model: EditorModel, before: MotionState, after: MotionState, text: str,
                 resample: bool = False):
        super().__init__(text)
        self.model = model
        self.before = before
        self.after = after
        self.resample = resample   # drawn around the pins: merges into the pin edit that asked for it
        self.merge_id = PIN_EDIT if resample else None

    def redo(self) -> None:
        self.model.restore_motion_state(self.after)

    def undo(self) -> None:
        self.model.restore_motion_state(self.before)


class PinsCommand(UndoCommand):
    """Adding, removing or clearing pins, and the resample drawn for them once it arrives."""

    merge_id = PIN_EDIT

    def __init__(self, model: EditorModel, before: Pins, after: Pins, text: str):
        super().__init__(text)
        self.model = model
        self.before = before
        self.after = after
        self.motion: tuple[MotionState, MotionState] | None = None

    def merge_with(self, other: UndoCommand) -> bool:
        # only the first resample after the pins changed belongs to them; a later one is a step of its own
        if self.motion is not None or not isinstance(other, MotionCommand) or not other.resample:
            return False
        self.motion = (other.before, other.after)
        self.text = f"{self.text} and resample"
        return True

    def redo(self) -> None:
        self.model.set_pins(self.after)
        if self.motion is not None:
            self.model.restore_motion_state(self.motion[1])

    def undo(self) -> None:
        if self.motion is not None:
            self.model.restore_motion_state(self.motion[0])
        self.model.set_pins(self.before)


class TempoCommand(UndoCommand):
    """A correction of the song's tempo (halved, doubled, tapped, typed, or back to the tracked one). Commands
    with the same ``run`` (one run of taps) merge: the run is one edit, ending at its last tempo."""

    merge_id = TEMPO_RUN

    def __init__(self, model: EditorModel, before: TempoCorrection | None, after: TempoCorrection | None,
                 text: str, run: object = None):
        super().__init__(text)
        self.model = model
        self.before = before
        self.after = after
        self.run = run

    def merge_with(self, other: UndoCommand) -> bool:
        if self.run is None or not isinstance(other, TempoCommand) or other.run != self.run:
            return False
        self.after = other.after
        return True

    def redo(self) -> None:
        self.model.set_tempo_correction(self.after)

    def undo(self) -> None:
        self.model.set_tempo_correction(self.before)
