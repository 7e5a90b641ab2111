"""Crash recovery: an autosave of unsaved work every minute, the offer to restore it at the next launch, and
the clean exit that leaves saved work nothing behind and keeps unsaved work for the next launch."""
from __future__ import annotations

import time
from pathlib import Path

from PySide6.QtCore import QObject, QTimer
from PySide6.QtWidgets import QMessageBox

from core.editing.model import EditorModel
from core.editing.undo import UndoStack
from core.project import mapping as project_map

from .os_errors import why
from .projects import ProjectsController

AUTOSAVE_MS = 60_000


class AutosaveController(QObject):
    """Autosaves the work of ``projects`` (its project id and song reference) into an ``AutosaveStore`` in
    ``autosave_dir`` and restores it through ``projects``; where the store cannot be made, autosave is off and
    the model says so."""

    def __init__(self, model: EditorModel, undo: UndoStack, projects: ProjectsController, dialog_parent=None,
                 autosave_dir=None):
        super().__init__(dialog_parent)
        self.model = model
        self.undo = undo
        self.projects = projects
        self.dialog_parent = dialog_parent
        from core.project import AutosaveStore, ProjectError
        try:
            self.autosave_store = AutosaveStore(autosave_dir)
        except ProjectError as e:
            self.autosave_store = None
            model.notify(f"Autosave is off: {e}", "warning")
        self.autosave_timer = QTimer(self)
        self.autosave_timer.setInterval(AUTOSAVE_MS)
        self.autosave_timer.timeout.connect(self.autosave)
        self.autosave_timer.start()

    def autosave(self) -> Path | None:
        """Write a crash-recovery copy when there are unsaved edits (every minute)."""
        if self.autosave_store is None or self.model.motion is None or self.undo.is_clean:
            return None
        from core.project import ProjectError
        try:
            project = project_map.to_project(self.model, self.projects.project_id, self.projects.song_ref)
            self.projects.project_id = project.id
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
            (Path(self.projects.song_ref.path).name if self.projects.song_ref is not None else None)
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
            from core.project import ProjectError
            try:
                project = self.autosave_store.recover(entry.id)
                self.autosave_store.adopt(entry)      # this session's now: its exit drops or keeps it
            except ProjectError as e:
                self.model.notify(f"The autosave could not be read: {e}", "error")
                return
            self.projects.project_id = project.id
            if entry.project_path:
                self.model.set_project_path(entry.project_path)
            if self.model.skeleton is None:
                self.projects.pending_project = (project, work)
            else:
                self.projects.apply_project(project, work)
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
        self.autosave_store.close(discard=True, keep={self.projects.project_id} if unsaved else ())
