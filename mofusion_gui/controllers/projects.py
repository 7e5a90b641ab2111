"""Projects (``.mofusion``): opened, saved and applied to the model with their own song; files dropped on the
window.

Every write is atomic (``core.io.atomic``): a full disk, a read-only folder or a crash while writing leaves the
previous file as it was, and the user is told in the window what happened and where.
"""
from __future__ import annotations

from pathlib import Path

from PySide6.QtWidgets import QFileDialog, QMessageBox

from core.editing.events import Event
from core.editing.model import EditorModel
from core.editing.undo import UndoStack
from core.project import mapping as project_map

from .generation import GenerationController
from .os_errors import why
from .recent import RecentFiles
from .songs import AUDIO_FILTER, AUDIO_SUFFIXES, SongsController


class ProjectsController:
    """Opens and saves projects; a project opened comes back with its own song (located by the user where its
    file is gone). The title the window should show is announced on :attr:`title_changed`."""

    def __init__(self, model: EditorModel, undo: UndoStack, generation: GenerationController,
                 songs: SongsController, recent: RecentFiles, dialog_parent=None):
        self.model = model
        self.undo = undo
        self.generation = generation
        self.songs = songs
        self.recent = recent
        self.dialog_parent = dialog_parent
        self.title_changed = Event("title_changed")     # (window title,)
        self.project_id: str | None = None
        self.pending_project = None             # (project, what restored work it is or None) awaiting the model
        self.song_ref = None                    # the project's song while another (or none) is loaded
        self.model.audio_changed.connect(self._on_audio_changed)

    def open_project_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self.dialog_parent, "Open a project", self.recent.last_dir(),
                                              "MoFusion projects (*.mofusion)")
        if path:
            self.open_project(path)

    def open_project(self, path) -> bool:
        from core.project import ProjectError
        try:
            project = project_map.load(path)
        except ProjectError as e:
            self.model.notify(str(e), "error")
            return False
        self.recent.add_recent(str(path))
        self.model.set_project_path(str(path))
        self.project_id = project.id
        ckpt = project.model.checkpoint if project.model is not None else None
        if ckpt and ckpt != self.model.checkpoint_path and Path(ckpt).exists():
            self.pending_project = (project, None)
            self.generation.open_checkpoint(ckpt, show_card=False)
        elif self.model.skeleton is None:
            self.pending_project = (project, None)       # applied once the model has loaded
        else:
            self.apply_project(project)
        return True

    def apply_pending_project(self) -> None:
        if self.pending_project is not None:
            (project, restored), self.pending_project = self.pending_project, None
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
        self.model.request_reframe()            # the views show the whole dance, the camera the dancer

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
        from core.project import ProjectError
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
        path, _ = QFileDialog.getSaveFileName(self.dialog_parent, "Save project", self.recent.last_dir("untitled.mofusion"),
                                              "MoFusion projects (*.mofusion)")
        if not path:
            return False
        if not path.endswith(".mofusion"):
            path += ".mofusion"
        return self.save_project_to(path)

    def save_project_to(self, path) -> bool:
        from core.project import ProjectError, save_project
        try:
            project = project_map.to_project(self.model, self.project_id, self.song_ref)
            save_project(project, path)
        except (ProjectError, project_map.ProjectMappingError, OSError) as e:
            self.model.notify(f"Could not save {Path(path).name}: {why(e)}", "error")
            return False
        self.project_id = project.id
        self.model.set_project_path(str(path))
        self.undo.set_clean()
        self.recent.add_recent(str(path))
        self.title_changed.emit(f"MoFusion Studio — {Path(path).name}")
        self.model.show_status(f"Saved {path}", 5000)
        return True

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
            self.songs.open_audio(path)
