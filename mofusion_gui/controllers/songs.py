"""What is opened to work on: songs, checkpoints and motions (your own mocap or an earlier export)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from PySide6.QtWidgets import QFileDialog

from core.editing.commands import MotionCommand, PinsCommand
from core.editing.model import EditorModel, MotionState
from core.editing.undo import UndoStack

from .generation import GenerationController
from .os_errors import why
from .recent import RecentFiles

AUDIO_SUFFIXES = (".wav", ".flac", ".ogg", ".mp3")
AUDIO_FILTER = "Audio (*.wav *.flac *.ogg *.mp3);;All files (*)"


class SongsController:
    """Opens songs and checkpoints (decoded and loaded by the worker, through ``generation``) and imports
    motions as an undoable new motion. Dialogs open over ``dialog_parent``."""

    def __init__(self, model: EditorModel, undo: UndoStack, generation: GenerationController, recent: RecentFiles,
                 dialog_parent=None):
        self.model = model
        self.undo = undo
        self.generation = generation
        self.recent = recent
        self.dialog_parent = dialog_parent

    def open_checkpoint_dialog(self) -> None:
        path = QFileDialog.getExistingDirectory(self.dialog_parent, "Open checkpoint folder", self.recent.last_dir())
        if path:
            self.generation.open_checkpoint(path)

    def open_audio(self, path) -> int:
        path = str(path)
        self.model.show_status(f"Loading {Path(path).name}…", 0)
        self.recent.add_recent(path)
        # the song chosen is the song from now on: the last one (and its tempo correction) is let go at once
        self.model.set_tempo_correction(None)
        if self.model.audio is not None:
            self.model.set_audio(None)
        return self.generation.load_audio(path)

    def open_audio_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self.dialog_parent, "Open a song", self.recent.last_dir(), AUDIO_FILTER)
        if path:
            self.open_audio(path)

    def import_motion_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(
            self.dialog_parent, "Import a motion to edit", self.recent.last_dir(),
            "Motion (*.bvh *.npz *.npy *.txt *.json *.amc *.pkl);;All files (*)")
        if path:
            self.import_motion(path)

    def import_motion(self, path) -> bool:
        """Make a motion file (your own mocap or an earlier export) the motion to edit, on its own rig, undoably."""
        from core.data.reference_motion import load_reference_motion
        from core.rig import RigFitError, fit_rig
        md = self.model
        path = Path(path)
        if md.skeleton is None:
            self.model.notify("The model is still loading; import the motion once it is ready", "warning")
            return False
        try:
            # the CLI's loader: at the model's frame rate (an NPZ at another rate is resampled), never a FIFO
            positions = load_reference_motion(path, md.fps, md.skeleton)
            fit = fit_rig(np.asarray(positions, dtype=np.float64), md.skeleton)
            md.set_rig_offsets(fit.offsets)
            after = MotionState(fit.positions.astype(np.float32))
            self.undo.push(MotionCommand(md, md.motion_state(), after, f"Import {path.name}"))
        except (ValueError, OSError, RigFitError) as e:
            self.model.notify(f"Could not import {path.name}: {why(e)}", "error")
            return False
        if md.pins and not md.pins.fits(md.n_frames, md.skeleton.n_joints):
            self.undo.push(PinsCommand(md, md.pins, type(md.pins)(), "Clear pins beyond the motion"))
        return True
