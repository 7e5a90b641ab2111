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

from core.editing import project as project_map
from core.editing.commands import MotionCommand, PinsCommand
from core.editing.events import Event
from core.editing.model import EditorModel, MotionState
from core.editing.undo import UndoStack

from .. import export
from .display import DisplayController
from .generation import GenerationController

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
    """Songs, checkpoints and motions opened, projects saved and restored, exports written. Dialogs open over
    ``dialog_parent``; the title the window should show is announced on :attr:`title_changed`."""

    def __init__(self, model: EditorModel, undo: UndoStack, generation: GenerationController,
                 display: DisplayController, controls, viewport, attention_panel, playback, qsettings,
                 dialog_parent=None, autosave_dir=None):
        super().__init__(dialog_parent)
        self.model = model
        self.undo = undo
        self.generation = generation
        self.display = display
        self.controls = controls
        self.viewport = viewport
        self.attention_panel = attention_panel
        self.playback = playback
        self.qsettings = qsettings
        self.dialog_parent = dialog_parent
        self.title_changed = Event("title_changed")     # (window title,)
        self.project_id: str | None = None
        self._pending_project = None            # (project, what restored work it is or None) awaiting the model
        self.song_ref = None                    # the project's song while another (or none) is loaded
        self.video_options = export.VideoOptions()      # the last MP4 export's size and overlays
        self.model.audio_changed.connect(self._on_audio_changed)
        from core.io.project import AutosaveStore, ProjectError
        try:
            self.autosave_store = AutosaveStore(autosave_dir)
        except ProjectError as e:
            self.autosave_store = None
            model.notify(f"Autosave is off: {e}", "warning")
        self.autosave_timer = QTimer(self)
        self.autosave_timer.setInterval(AUTOSAVE_MS)
        self.autosave_timer.timeout.connect(self.autosave)
        self.autosave_timer.start()

    # --- songs, checkpoints, motions ----------------------------------------------------------------
    def open_checkpoint_dialog(self) -> None:
        path = QFileDialog.getExistingDirectory(self.dialog_parent, "Open checkpoint folder", self.last_dir())
        if path:
            self.generation.open_checkpoint(path)

    def open_audio(self, path) -> int:
        path = str(path)
        self.model.show_status(f"Loading {Path(path).name}…", 0)
        self.add_recent(path)
        # the song chosen is the song from now on: the last one (and its tempo correction) is let go at once
        self.model.set_tempo_correction(None)
        if self.model.audio is not None:
            self.model.set_audio(None)
        return self.generation.load_audio(path)

    def open_audio_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self.dialog_parent, "Open a song", self.last_dir(), AUDIO_FILTER)
        if path:
            self.open_audio(path)

    def import_motion_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(
            self.dialog_parent, "Import a motion to edit", self.last_dir(),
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

    # --- projects -----------------------------------------------------------------------------------
    def open_project_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self.dialog_parent, "Open a project", self.last_dir(),
                                              "MoFusion projects (*.mofusion)")
        if path:
            self.open_project(path)

    def open_project(self, path) -> bool:
        from core.io.project import ProjectError
        try:
            project = project_map.load(path)
        except ProjectError as e:
            self.model.notify(str(e), "error")
            return False
        self.add_recent(str(path))
        self.model.set_project_path(str(path))
        self.project_id = project.id
        ckpt = project.model.checkpoint if project.model is not None else None
        if ckpt and ckpt != self.model.checkpoint_path and Path(ckpt).exists():
            self._pending_project = (project, None)
            self.generation.open_checkpoint(ckpt, show_card=False)
        elif self.model.skeleton is None:
            self._pending_project = (project, None)       # applied once the model has loaded
        else:
            self.apply_project(project)
        return True

    def apply_pending_project(self) -> None:
        if self._pending_project is not None:
            (project, restored), self._pending_project = self._pending_project, None
            self.apply_project(project, restored)

    def apply_project(self, project, restored: str | None = None) -> None:
        """Show ``project`` with its own song; ``restored`` (what the work is) for an autosave restored: its
        work is unsaved until it is saved."""
        try:
            project_map.apply_project(self.model, project)
        except project_map.ProjectMappingError as e:
            self.model.notify(str(e), "error")
            return
        self.undo.clear()
        if restored:
            self.undo.reset_clean()       # the restored work is in no project file yet
        else:
            self.undo.set_clean()
        self.title_changed.emit(f"MoFusion Studio — {Path(self.model.project_path or 'untitled').name}")
        self.model.notify(f"Restored {restored}" if restored else
                          f"Opened project {Path(self.model.project_path or '').name}")
        self._show_song_of(project)             # after the note: a missing song's warning is the one left shown
        self.display.reframe()

    def _show_song_of(self, project) -> None:
        """The project's song, never another: the song loaded before (the demo song, the last one) is let go at
        once; until the project's own is loaded (or where it is missing) saves keep its reference."""
        audio, ref = self.model.audio, project.audio
        # the song loaded is this project's own (decoded already, even if its file has gone since): it stays
        same = audio is not None and ref is not None and audio.path is not None \
            and Path(audio.path).resolve() == Path(ref.path).resolve()
        self.song_ref = ref
        self.generation.drop_audio_loads()
        if audio is not None and not same:
            self.model.set_audio(None)
        if project.missing_audio:
            self._locate_audio(project, shown=same)
        elif ref is not None:
            self.generation.load_audio(ref.path)         # the song field says it is loading

    def _on_audio_changed(self) -> None:
        if self.model.audio is not None:
            self.song_ref = None                 # the song now loaded is the project's

    def _locate_audio(self, project, shown: bool = False) -> None:
        """Ask for the project's missing song; ``shown``: it is decoded in the window already (plays on)."""
        missing = project.missing_audio
        if not shown:
            self.generation.songs.missing(missing)
        answer = QMessageBox.question(self.dialog_parent, "Song not found",
                                      f"The project's song was not found:\n{missing}\n\nLocate it?")
        if answer != QMessageBox.StandardButton.Yes:
            self.model.notify(f"The project's song is missing ({missing}); " +
                              ("it plays from memory until the window closes" if shown else
                               "playback is silent until you open it (File > Open song)"), "warning")
            return
        path, _ = QFileDialog.getOpenFileName(self.dialog_parent, f"Locate {Path(missing).name}", str(Path(missing).parent),
                                              AUDIO_FILTER)
        if not path:
            return
        from core.io.project import ProjectError
        try:
            _, note = project_map.relocate(project, path)
        except ProjectError as e:
            self.model.notify(str(e), "error")
            return
        if note:
            self.model.notify(note, "warning")
        self.song_ref = project.audio
        self.generation.load_audio(path)

    def save_project(self) -> bool:
        if self.model.project_path is None:
            return self.save_project_as()
        return self.save_project_to(self.model.project_path)

    def save_project_as(self) -> bool:
        path, _ = QFileDialog.getSaveFileName(self.dialog_parent, "Save project", self.last_dir("untitled.mofusion"),
                                              "MoFusion projects (*.mofusion)")
        if not path:
            return False
        if not path.endswith(".mofusion"):
            path += ".mofusion"
        return self.save_project_to(path)

    def save_project_to(self, path) -> bool:
        from core.io.project import ProjectError, save_project
        try:
            project = project_map.to_project(self.model, self.project_id, self.song_ref)
            save_project(project, path)
        except (ProjectError, project_map.ProjectMappingError, OSError) as e:
            self.model.notify(f"Could not save {Path(path).name}: {why(e)}", "error")
            return False
        self.project_id = project.id
        self.model.set_project_path(str(path))
        self.undo.set_clean()
        self.add_recent(str(path))
        self.title_changed.emit(f"MoFusion Studio — {Path(path).name}")
        self.model.show_status(f"Saved {path}", 5000)
        return True

    def autosave(self) -> Path | None:
        """Write a crash-recovery copy when there are unsaved edits (every minute)."""
        if self.autosave_store is None or self.model.motion is None or self.undo.is_clean:
            return None
        from core.io.project import ProjectError
        try:
            project = project_map.to_project(self.model, self.project_id, self.song_ref)
            self.project_id = project.id
            return self.autosave_store.write(project, self.work_label(), self.model.project_path)
        except (ProjectError, project_map.ProjectMappingError, OSError) as e:
            self.model.notify(f"Autosave failed: {why(e)}", "warning")
            return None

    def work_label(self) -> str:
        """What the work in the window is, for the next launch's offer: its project file, or the dance."""
        md = self.model
        if md.project_path:
            return Path(md.project_path).name
        song = Path(md.audio.path).name if md.audio is not None and md.audio.path else \
            (Path(self.song_ref.path).name if self.song_ref is not None else None)
        return f"an untitled {round(md.duration, 1):g} s dance" + (f" to {song}" if song else "")

    def offer_recovery(self) -> None:
        if self.autosave_store is None:
            return
        pending = self.autosave_store.pending()
        if not pending:
            return
        entry = pending[0]
        when = time.strftime("%Y-%m-%d %H:%M", time.localtime(entry.saved_at))
        work = f"unsaved work on {entry.label or 'an untitled dance'} from {when}"
        text = (f"{work[0].upper() + work[1:]} was kept when MoFusion Studio closed." if entry.kept else
                f"MoFusion Studio did not close cleanly: {work} was autosaved.")
        answer = QMessageBox.question(self.dialog_parent, "Restore unsaved work?", f"{text}\n\nRestore it?",
                                      QMessageBox.StandardButton.Yes | QMessageBox.StandardButton.Discard
                                      | QMessageBox.StandardButton.Ignore, QMessageBox.StandardButton.Yes)
        if answer == QMessageBox.StandardButton.Yes:
            from core.io.project import ProjectError
            try:
                project = self.autosave_store.recover(entry.id)
                self.autosave_store.adopt(entry)      # this session's now: its exit drops or keeps it
            except ProjectError as e:
                self.model.notify(f"The autosave could not be read: {e}", "error")
                return
            self.project_id = project.id
            if entry.project_path:
                self.model.set_project_path(entry.project_path)
            if self.model.skeleton is None:
                self._pending_project = (project, work)
            else:
                self.apply_project(project, work)
        elif answer == QMessageBox.StandardButton.Discard:
            self.autosave_store.discard(entry.id)

    def close(self) -> None:
        """A clean exit: saved work leaves no autosave; unsaved work is autosaved once more and kept for the
        next launch to offer (as kept work, not as a crash)."""
        self.autosave_timer.stop()
        if self.autosave_store is None:
            return
        unsaved = self.model.motion is not None and not self.undo.is_clean
        if unsaved:
            self.autosave()
        self.autosave_store.close(discard=True, keep={self.project_id} if unsaved else ())

    # --- recent files, drops ------------------------------------------------------------------------
    def last_dir(self, name: str = "") -> str:
        recent = self.recent_files()
        folder = str(Path(recent[0]).parent) if recent else str(Path.home())
        return str(Path(folder) / name) if name else folder

    def recent_files(self) -> list[str]:
        value = self.qsettings.value("recent_files", [])
        if isinstance(value, str):
            value = [value]
        return [str(v) for v in (value or [])]

    def add_recent(self, path: str) -> None:
        path = str(Path(path).resolve())
        items = [path] + [p for p in self.recent_files() if p != path]
        self.qsettings.setValue("recent_files", items[:RECENT_LIMIT])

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
        video = None
        if kind == "mp4":       # its size and overlays first (kept for the next export), then the file
            from ..video_dialog import VideoExportDialog
            dialog = VideoExportDialog(self.viewport.image_size(), self.video_options, self.dialog_parent)
            if dialog.exec() != VideoExportDialog.DialogCode.Accepted:
                return
            video = self.video_options = dialog.options()
        stem = Path(self.model.project_path or "dance").stem
        path, _ = QFileDialog.getSaveFileName(self.dialog_parent, f"Export {kind.upper()}", self.last_dir(f"{stem}.{kind}"),
                                              EXPORT_FILTERS[kind])
        if path:
            if not path.lower().endswith(f".{kind}"):
                path += f".{kind}"
            self.export(kind, path, video)

    def export(self, kind: str, path, video: export.VideoOptions | None = None) -> Path | None:
        """Export ``kind`` ("bvh", "npz", "mp4", "png") to ``path`` (an MP4 as ``video`` says, else 720p without
        overlays); a failure becomes a notification."""
        try:
            if kind == "bvh":
                export.export_bvh(self.model, path)
            elif kind == "npz":
                export.export_npz(self.model, path)
            elif kind == "mp4":
                self._export_mp4(path, video or export.VideoOptions())
            elif kind == "png":
                self.attention_panel.export_png(path)
            else:
                raise ValueError(f"unknown export kind {kind!r}")
        except (ValueError, OSError) as e:
            self.model.notify(f"Export of {Path(path).name} failed: {why(e)}", "error")
            return None
        self.model.show_status(f"Exported {path}", 5000)
        return Path(path)

    def _export_mp4(self, path, video: export.VideoOptions) -> None:
        n = self.model.n_frames
        dialog = QProgressDialog("Rendering video…", "Cancel", 0, max(1, n), self.dialog_parent)
        dialog.setWindowModality(Qt.WindowModality.WindowModal)
        dialog.setMinimumDuration(500)

        def progress(i: int, total: int) -> bool:
            dialog.setValue(i)
            QApplication.processEvents()
            return not dialog.wasCanceled()
        playback = self.playback
        was_playing = playback.playing
        playback.pause()
        try:
            export.export_mp4(self.model, self.viewport, path, progress, video)
        finally:
            dialog.setValue(dialog.maximum())
            dialog.close()
            self.display.redraw()              # the view's own overlays again
            if was_playing:
                playback.play()
