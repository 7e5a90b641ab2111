"""Exports: BVH, NPZ and MP4 of the motion shown (``mofusion_gui.export``), the attention heatmap as PNG.

Every write is atomic (``core.io.atomic``): a full disk or a read-only folder leaves the previous file as it
was, and the window says what happened and where.
"""
from __future__ import annotations

from pathlib import Path

from PySide6.QtCore import Qt
from PySide6.QtWidgets import QApplication, QFileDialog, QProgressDialog

from core.editing.model import EditorModel

from .. import export
from .display import DisplayController
from .os_errors import why
from .recent import RecentFiles

EXPORT_FILTERS = {"bvh": "BVH motion (*.bvh)", "npz": "NumPy motion (*.npz)", "mp4": "MP4 video (*.mp4)",
                  "png": "PNG image (*.png)"}


class ExportController:
    """Writes the exports of the File menu; a failure becomes a notification on the model."""

    def __init__(self, model: EditorModel, viewport, attention_panel, display: DisplayController, playback,
                 recent: RecentFiles, dialog_parent=None):
        self.model = model
        self.viewport = viewport              # a views.viewport_protocol.Viewport
        self.attention_panel = attention_panel
        self.display = display
        self.playback = playback
        self.recent = recent
        self.dialog_parent = dialog_parent
        self.video_options = export.VideoOptions()      # the last MP4 export's size and overlays

    def export_dialog(self, kind: str) -> None:
        video = None
        if kind == "mp4":       # its size and overlays first (kept for the next export), then the file
            from ..video_dialog import VideoExportDialog
            dialog = VideoExportDialog(self.viewport.image_size(), self.video_options, self.dialog_parent)
            if dialog.exec() != VideoExportDialog.DialogCode.Accepted:
                return
            video = self.video_options = dialog.options()
        stem = Path(self.model.project_path or "dance").stem
        path, _ = QFileDialog.getSaveFileName(self.dialog_parent, f"Export {kind.upper()}", self.recent.last_dir(f"{stem}.{kind}"),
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
            # the video steps the one clock, frame by frame; the viewport follows it (and its overlays come back)
            export.export_mp4(self.model, self.viewport, path, progress, video, seek=self.display.seek_frame)
        finally:
            dialog.setValue(dialog.maximum())
            dialog.close()
            if was_playing:
                playback.play()
