"""Editing: pins, candidates and variations, as undo commands on the model.

A pin edit is announced on :attr:`EditingController.pins_edited` with the frames it changed (the generation
controller resamples them); undoing or redoing one is not an edit and resamples nothing."""
from __future__ import annotations

from collections.abc import Callable

import numpy as np

from core.editing.commands import MotionCommand, PinsCommand
from core.editing.events import Event
from core.editing.history import HistoryEntry
from core.editing.model import EditorModel, MotionState
from core.editing.pins import Pin, Pins, changed_frames
from core.editing.undo import UndoStack


class EditingController:
    def __init__(self, model: EditorModel, undo: UndoStack, seek: Callable[[float], None]):
        self.model = model
        self.undo = undo
        self.seek = seek                         # moves the one playhead (the playback clock with it)
        self.pins_edited = Event("pins_edited")  # (changed frames (N,) bool, or None without a motion)

    # --- pins ---------------------------------------------------------------------------------------
    def push_pins(self, pins: Pins, text: str) -> None:
        md = self.model
        changed = changed_frames(md.pins, pins, md.n_frames) if md.motion is not None else None
        self.undo.push(PinsCommand(md, md.pins, pins, text))
        self.pins_edited.emit(changed)

    def _region(self) -> tuple[int, int] | None:
        return self.model.frames_of(self.model.loop) or self.model.frames_of(self.model.window)

    def snapped_frame(self, frame: int) -> int:
        """``frame``, or the frame of the nearest music beat when *Snap keyframes to beats* is on."""
        md = self.model
        if not md.settings.snap_to_beats or md.audio is None or not len(md.beats):
            return int(frame)
        beats = np.round(np.asarray(md.beats) * md.fps).astype(int)       # at the corrected tempo
        beats = beats[(beats >= 0) & (beats < max(1, md.n_frames))]
        if not len(beats):
            return int(frame)
        return int(beats[np.argmin(np.abs(beats - frame))])

    def pin_keyframe(self, frame: int | None = None) -> None:
        md = self.model
        if md.motion is None:
            md.notify("Generate a motion first: a keyframe pins one of its poses")
            return
        f = self.snapped_frame(md.current_frame if frame is None else frame)
        if f != md.current_frame:
            self.seek(f / md.fps)
        self.push_pins(md.pins.added(Pin.from_motion("keyframe", md.motion, f, f + 1)), f"Pin keyframe {f}")

    def pin_seed(self) -> None:
        md = self.model
        if md.motion is None:
            return
        a, b = md.frames_of(md.loop) or (0, max(1, md.current_frame + 1))
        self.push_pins(md.pins.added(Pin.from_motion("seed", md.motion, a, b)), f"Pin seed frames {a}-{b - 1}")

    def pin_group(self, group: str) -> None:
        md = self.model
        if md.motion is None:
            return
        a, b = self._region() or (0, md.n_frames)
        joints = tuple(md.skeleton.joint_group(group))
        self.push_pins(md.pins.added(Pin.from_motion("joints", md.motion, a, b, joints, group)),
                       f"Pin {group} over frames {a}-{b - 1}")

    def pin_joint(self, joint: int, position) -> None:
        """Pin ``joint`` at world ``position`` on the current frame (a dragged joint); the rest follows."""
        md = self.model
        if md.motion is None:
            return
        f = md.current_frame
        values = np.array(md.motion[f:f + 1, [joint]], dtype=np.float64)
        values[0, 0] = np.asarray(position, dtype=np.float64)
        name = md.skeleton.joint_names[joint] if md.skeleton is not None else str(joint)
        root = None if joint == 0 else md.motion[f:f + 1, 0]
        pin = Pin("joints", f, f + 1, (int(joint),), values, name, root)
        pin.validate(md.n_frames, md.motion.shape[1])
        pins = Pins(tuple(p for p in md.pins.items
                          if not (p.kind == "joints" and p.start == f and p.joints == (int(joint),)))).added(pin)
        self.push_pins(pins, f"Pin {name} at frame {f}")

    def unpin_here(self) -> None:
        md = self.model
        pins = md.pins.without_frame(md.current_frame)
        if len(pins) != len(md.pins):
            self.push_pins(pins, f"Unpin frame {md.current_frame}")

    def clear_pins(self) -> None:
        if self.model.pins:
            self.undo.push(PinsCommand(self.model, self.model.pins, Pins(), "Clear pins"))

    # --- candidates and variations ------------------------------------------------------------------
    def select_candidate(self, index: int) -> None:
        md = self.model
        if not md.candidates or index == md.candidate_index or not 0 <= index < len(md.candidates):
            return
        after = MotionState(md.candidates[index], md.candidates, index)
        self.undo.push(MotionCommand(md, md.motion_state(), after, f"Show candidate {index + 1}"))

    def step_candidate(self, delta: int) -> None:
        n = len(self.model.candidates)
        if n > 1:
            self.select_candidate((self.model.candidate_index + delta) % n)

    def keep_candidate(self) -> None:
        md = self.model
        if md.candidates:
            self.undo.push(MotionCommand(md, md.motion_state(), MotionState(md.motion, (), 0),
                                         f"Keep candidate {md.candidate_index + 1}"))

    def restore_variation(self, entry: HistoryEntry) -> None:
        if entry.motion is not None:
            self.undo.push(MotionCommand(self.model, self.model.motion_state(),
                                         MotionState(entry.motion), f"Restore {entry.label}"))

    def fill_history(self, menu) -> None:
        menu.clear()
        entries = self.model.history
        if not entries:
            menu.addAction("(none yet)").setEnabled(False)
        for i, h in reversed(list(enumerate(entries))):
            menu.addAction(f"{i + 1}. {h.label} (seed {h.seed})", lambda e=h: self.restore_variation(e))
