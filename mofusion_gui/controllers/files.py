"""Files: songs, checkpoints, motions, projects, autosave, recent files and exports.

Every write is atomic (``core.io.atomic``): a full disk, a read-only folder or a crash while writing leaves the
previous file as it was, and the user is told in the window what happened and where.
"""
from __future__ import annotations

import errno
import time
from pathlib import Path

import numpy as np
from PySide6.QtCore import QObject, Qt, QTimer
from PySide6.QtWidgets import QApplication, QFileDialog, QMessageBox, QProgressDialog

from .. import export
from ..commands import MotionCommand, PinsCommand
from ..project_model import MotionState

AUDIO_SUFFIXES = (".wav", ".flac", ".ogg", ".mp3")
AUDIO_FILTER = "Audio (*.wav *.flac *.ogg *.mp3);;All files (*)"
AUTOSAVE_MS = 60_000
RECENT_LIMIT = 8
EXPORT_FILTERS = {"bvh": "BVH motion (*.bvh)", "npz": "NumPy motion (*.npz)", "mp4": "MP4 video (*.mp4)",
                  "png": "PNG image (*.png)"}


def why(e: BaseException) -> str:
    """An OS error in the user's words (a full disk, a read-only folder), else its own message."""
    if isinstance(e, OSError) and isinstance(getattr(e, "message", None), str):
        return e.message                      # core.io.atomic.WriteError says it all, file and reason
    if isinstance(e, OSError):
        where = f" ({e.filename})" if getattr(e, "filename", None) else ""
        if e.errno == errno.ENOSPC:
            return f"the disk is full{where}; the previous file is unchanged"
        if e.errno == errno.EROFS:
            return f"the folder is on a read-only disk{where}; the previous file is unchanged"
        if e.errno in (errno.EACCES, errno.EPERM):
            return f"no permission to write there{where}; the previous file is unchanged"
        if e.errno == errno.EDQUOT:
            return f"the disk quota is used up{where}; the previous file is unchanged"
    return str(e)


class FilesController(QObject):
    def __init__(self, window, autosave_dir=None):
        super().__init__(window)
        self.w = window
        self.model = window.model
        self.project_id: str | None = None
        self._pending_project = None
        from core.io.project import AutosaveStore, ProjectError
        try:
            self.autosave_store = AutosaveStore(autosave_dir)
        except ProjectError as e:
            self.autosave_store = None
            window.notify("warning", f"Autosave is off: {e}")
        self.autosave_timer = QTimer(self)
        self.autosave_timer.setInterval(AUTOSAVE_MS)
        self.autosave_timer.timeout.connect(self.autosave)
        self.autosave_timer.start()

    # --- songs, checkpoints, motions ----------------------------------------------------------------
    def open_checkpoint_dialog(self) -> None:
        path = QFileDialog.getExistingDirectory(self.w, "Open checkpoint folder", self.last_dir())
        if path:
            self.w.generation.open_checkpoint(path)

    def open_audio(self, path) -> int:
        path = str(path)
        self.w.statusBar().showMessage(f"Loading {Path(path).name}…")
        self.add_recent(path)
        return self.w.generation.load_audio(path)

    def open_audio_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self.w, "Open a song", self.last_dir(), AUDIO_FILTER)
        if path:
            self.open_audio(path)

    def import_motion_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(
            self.w, "Import a motion to edit", self.last_dir(),
            "Motion (*.bvh *.npz *.npy *.txt *.json *.amc *.pkl);;All files (*)")
        if path:
            self.import_motion(path)

    def import_motion(self, path) -> bool:
        """Make a motion file (your own mocap or an earlier export) the motion to edit, on its own rig, undoably."""
        from core.limits import check_regular_file
        from core.rig import RigFitError, fit_rig
        md = self.model
        path = Path(path)
        if md.skeleton is None:
            self.w.notify("warning", "The model is still loading; import the motion once it is ready")
            return False
        try:
            check_regular_file(path, path.name, ValueError)     # never block on a FIFO or read a device
            if path.suffix.lower() == ".npz":
                from core.io.npz import load_motion_npz
                positions, fps, skeleton, _ = load_motion_npz(path)
                if abs(fps - md.fps) > 1e-6:
                    raise ValueError(f"{path.name} runs at {fps:g} fps but the model at {md.fps:g} fps")
            else:
                from core.data.loaders import load_motion
                clip = load_motion(path, fps=md.fps)
                positions, skeleton = clip.positions, clip.skeleton
            if skeleton.n_joints != md.skeleton.n_joints:
                raise ValueError(f"{path.name} has {skeleton.n_joints} joints; the model's skeleton has "
                                 f"{md.skeleton.n_joints}")
            fit = fit_rig(np.asarray(positions, dtype=np.float64), md.skeleton)
            md.set_rig_offsets(fit.offsets)
            after = MotionState(fit.positions.astype(np.float32))
            self.w.undo_stack.push(MotionCommand(md, md.motion_state(), after, f"Import {path.name}"))
        except (ValueError, OSError, RigFitError) as e:
            self.w.notify("error", f"Could not import {path.name}: {why(e)}")
            return False
        if md.pins and not md.pins.fits(md.n_frames, md.skeleton.n_joints):
            self.w.undo_stack.push(PinsCommand(md, md.pins, type(md.pins)(), "Clear pins beyond the motion"))
        return True

    # --- projects -----------------------------------------------------------------------------------
    def open_project_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self.w, "Open a project", self.last_dir(),
                                              "MoFusion projects (*.mofusion)")
        if path:
            self.open_project(path)

    def open_project(self, path) -> bool:
        from core.io.project import ProjectError
        try:
            project = export.load(path)
        except ProjectError as e:
            self.w.notify("error", str(e))
            return False
        self.add_recent(str(path))
        self.model.set_project_path(str(path))
        self.project_id = project.id
        ckpt = project.model.checkpoint if project.model is not None else None
        if ckpt and ckpt != self.model.checkpoint_path and Path(ckpt).exists():
            self._pending_project = project
            self.w.generation.open_checkpoint(ckpt, show_card=False)
        elif self.model.skeleton is None:
            self._pending_project = project       # applied once the model has loaded
        else:
            self.apply_project(project)
        return True

    def apply_pending_project(self) -> None:
        if self._pending_project is not None:
            project, self._pending_project = self._pending_project, None
            self.apply_project(project)

    def apply_project(self, project) -> None:
        try:
            export.apply_project(self.model, project)
        except export.ExportError as e:
            self.w.notify("error", str(e))
            return
        self.w.undo_stack.clear()
        self.w.undo_stack.setClean()
        if project.missing_audio:
            self._locate_audio(project)
        elif project.audio is not None:
            self.w.generation.load_audio(project.audio.path)
        self.w.display.reframe()
        self.w.setWindowTitle(f"MoFusion Studio — {Path(self.model.project_path or 'untitled').name}")
        self.w.notify("info", f"Opened project {Path(self.model.project_path or '').name}")

    def _locate_audio(self, project) -> None:
        missing = project.missing_audio
        answer = QMessageBox.question(self.w, "Song not found",
                                      f"The project's song was not found:\n{missing}\n\nLocate it?")
        if answer != QMessageBox.StandardButton.Yes:
            self.w.notify("warning", f"The project's song is missing ({Path(missing).name}); playback is silent")
            return
        path, _ = QFileDialog.getOpenFileName(self.w, f"Locate {Path(missing).name}", str(Path(missing).parent),
                                              AUDIO_FILTER)
        if not path:
            return
        _, note = export.relocate(project, path)
        if note:
            self.w.notify("warning", note)
        self.w.generation.load_audio(path)

    def save_project(self) -> bool:
        if self.model.project_path is None:
            return self.save_project_as()
        return self.save_project_to(self.model.project_path)

    def save_project_as(self) -> bool:
        path, _ = QFileDialog.getSaveFileName(self.w, "Save project", self.last_dir("untitled.mofusion"),
                                              "MoFusion projects (*.mofusion)")
        if not path:
            return False
        if not path.endswith(".mofusion"):
            path += ".mofusion"
        return self.save_project_to(path)

    def save_project_to(self, path) -> bool:
        from core.io.project import ProjectError, save_project
        try:
            project = export.to_project(self.model, self.project_id)
            save_project(project, path)
        except (ProjectError, export.ExportError, OSError) as e:
            self.w.notify("error", f"Could not save {Path(path).name}: {why(e)}")
            return False
        self.project_id = project.id
        self.model.set_project_path(str(path))
        self.w.undo_stack.setClean()
        self.add_recent(str(path))
        self.w.setWindowTitle(f"MoFusion Studio — {Path(path).name}")
        self.w.statusBar().showMessage(f"Saved {path}", 5000)
        return True

    def autosave(self) -> Path | None:
        """Write a crash-recovery copy when there are unsaved edits (every minute)."""
        if self.autosave_store is None or self.model.motion is None or self.w.undo_stack.isClean():
            return None
        from core.io.project import ProjectError
        try:
            project = export.to_project(self.model, self.project_id)
            self.project_id = project.id
            return self.autosave_store.write(project)
        except (ProjectError, export.ExportError, OSError) as e:
            self.w.notify("warning", f"Autosave failed: {why(e)}")
            return None

    def offer_recovery(self) -> None:
        if self.autosave_store is None:
            return
        pending = self.autosave_store.pending()
        if not pending:
            return
        entry = pending[0]
        when = time.strftime("%Y-%m-%d %H:%M", time.localtime(entry.saved_at))
        answer = QMessageBox.question(self.w, "Restore unsaved work?",
                                      f"MoFusion Studio did not close cleanly. An autosave from {when} "
                                      "was found.\n\nRestore it?",
                                      QMessageBox.StandardButton.Yes | QMessageBox.StandardButton.Discard
                                      | QMessageBox.StandardButton.Ignore)
        if answer == QMessageBox.StandardButton.Yes:
            from core.io.project import ProjectError
            try:
                project = self.autosave_store.recover(entry.id)
            except ProjectError as e:
                self.w.notify("error", f"The autosave could not be read: {e}")
                return
            self.project_id = project.id
            if self.model.skeleton is None:
                self._pending_project = project
            else:
                self.apply_project(project)
        elif answer == QMessageBox.StandardButton.Discard:
            self.autosave_store.discard(entry.id)

    def close(self) -> None:
        self.autosave_timer.stop()
        if self.autosave_store is not None:
            self.autosave_store.close(discard=True)

    # --- recent files, drops ------------------------------------------------------------------------
    def last_dir(self, name: str = "") -> str:
        recent = self.recent_files()
        folder = str(Path(recent[0]).parent) if recent else str(Path.home())
        return str(Path(folder) / name) if name else folder

    def recent_files(self) -> list[str]:
        value = self.w.qsettings.value("recent_files", [])
        if isinstance(value, str):
            value = [value]
        return [str(v) for v in (value or [])]

    def add_recent(self, path: str) -> None:
        path = str(Path(path).resolve())
        items = [path] + [p for p in self.recent_files() if p != path]
        self.w.qsettings.setValue("recent_files", items[:RECENT_LIMIT])

    def fill_recent(self, menu) -> None:
        menu.clear()
        files = [f for f in self.recent_files() if Path(f).exists()]
        if not files:
            menu.addAction("(none)").setEnabled(False)
        for f in files:
            opener = self.open_project if f.endswith(".mofusion") else self.open_audio
            menu.addAction(Path(f).name, lambda p=f, o=opener: o(p)).setToolTip(f)

    @staticmethod
    def dropped_path(mime) -> Path | None:
        if not mime.hasUrls():
            return None
        for url in mime.urls():
            if url.isLocalFile():
                p = Path(url.toLocalFile())
                if p.suffix.lower() in AUDIO_SUFFIXES + (".mofusion",):
                    return p
        return None

    def open_dropped(self, path: Path) -> None:
        if path.suffix.lower() == ".mofusion":
            self.open_project(path)
        else:
            self.open_audio(path)

    # --- exports ------------------------------------------------------------------------------------
    def export_dialog(self, kind: str) -> None:
        stem = Path(self.model.project_path or "dance").stem
        path, _ = QFileDialog.getSaveFileName(self.w, f"Export {kind.upper()}", self.last_dir(f"{stem}.{kind}"),
                                              EXPORT_FILTERS[kind])
        if path:
            if not path.lower().endswith(f".{kind}"):
                path += f".{kind}"
            self.export(kind, path)

    def export(self, kind: str, path) -> Path | None:
        """Export ``kind`` ("bvh", "npz", "mp4", "png") to ``path``; a failure becomes a notification."""
        try:
            if kind == "bvh":
                export.export_bvh(self.model, path)
            elif kind == "npz":
                export.export_npz(self.model, path)
            elif kind == "mp4":
                self._export_mp4(path)
            elif kind == "png":
                self.w.attention_panel.export_png(path)
            else:
                raise ValueError(f"unknown export kind {kind!r}")
        except (ValueError, OSError) as e:
            self.w.notify("error", f"Export of {Path(path).name} failed: {why(e)}")
            return None
        self.w.statusBar().showMessage(f"Exported {path}", 5000)
        return Path(path)

    def _export_mp4(self, path) -> None:
        n = self.model.n_frames
        dialog = QProgressDialog("Rendering video…", "Cancel", 0, max(1, n), self.w)
        dialog.setWindowModality(Qt.WindowModality.WindowModal)
        dialog.setMinimumDuration(500)

        def progress(i: int, total: int) -> bool:
            dialog.setValue(i)
            QApplication.processEvents()
            return not dialog.wasCanceled()
        playback = self.w.playback
        was_playing = playback.playing
        playback.pause()
        try:
            export.export_mp4(self.model, self.w.viewport, path, progress)
        finally:
            dialog.setValue(dialog.maximum())
            dialog.close()
            if was_playing:
                playback.play()
