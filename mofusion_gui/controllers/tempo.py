"""Tempo corrections: the controls' halve, double, tap, type, meter and reset become undoable edits of the model
(``core.editing.commands.TempoCommand``); the beats they give are then the song's beats everywhere. A correction
is made on the beats shown: those tracked at the prompt's style (``EditorModel.beat_style``), or those an earlier
correction was made on, and keeps them whatever the prompt names later."""
from __future__ import annotations

import dataclasses
import time

from core.editing.commands import TempoCommand
from core.editing.model import EditorModel
from core.editing.tempo import TapTempo, TempoCorrection, TempoError, doubled, halved
from core.editing.undo import UndoStack


class TempoController:
    def __init__(self, model: EditorModel, undo: UndoStack, clock=time.monotonic):
        self.model = model
        self.undo = undo
        self.clock = clock
        self.taps = TapTempo()

    def _push(self, after: TempoCorrection | None, text: str, run: object = None) -> None:
        md = self.model
        if md.audio is None:
            md.notify("Open a song first: the tempo is the song's", "warning")
            return
        before = md.tempo_correction
        if after is not None:
            after = dataclasses.replace(after, style=before.style if before is not None else md.beat_style)
        if after == before:
            return
        self.undo.push(TempoCommand(md, before, after, text, run))
        md.show_status(f"Tempo: {md.tempo.label()}" + ("" if md.tempo.corrected else " (as tracked)"), 5000)

    def _meter(self) -> int:
        t = self.model.tempo
        return t.beats_per_bar if t is not None else 4

    def halve(self) -> None:
        t = self.model.tempo
        if t is not None and t.bpm is not None:
            self._push(halved(t), "Halve the tempo")

    def double(self) -> None:
        t = self.model.tempo
        if t is not None and t.bpm is not None:
            self._push(doubled(t), "Double the tempo")

    def set_bpm(self, bpm: float, text: str | None = None, run: object = None) -> None:
        try:
            after = TempoCorrection(bpm, self._meter())
        except TempoError as e:
            self.model.notify(str(e), "warning")
            return
        t = self.model.tempo
        if t is not None and t.bpm is not None and round(t.bpm, 1) == round(after.bpm, 1) \
                and t.beats_per_bar == after.beats_per_bar:
            return                       # the spin box echoing the tempo shown: no edit
        self._push(after, text or f"Set the tempo to {after.bpm:.1f} BPM", run)

    def set_meter(self, beats_per_bar: int) -> None:
        t = self.model.tempo
        if t is None or t.bpm is None or t.beats_per_bar == beats_per_bar:
            return
        self._push(TempoCorrection(t.bpm, beats_per_bar), f"Set the meter to {beats_per_bar}/4")

    def tap(self) -> None:
        """One tap; from the second on, the tempo of the taps so far. A run of taps is one edit (its commands
        merge), which one undo takes back."""
        bpm = self.taps.tap(self.clock())
        if bpm is None:
            self.model.show_status("Tap along with the beat…", 2500)
            return
        self.set_bpm(bpm, "Tap the tempo", run=("taps", self.taps.times[0]))

    def reset(self) -> None:
        self._push(None, "Back to the tracked tempo")
