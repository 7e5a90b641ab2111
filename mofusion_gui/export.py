"""Exports of the editor's model: BVH, NPZ and MP4 (the project mapping is :mod:`core.project.mapping`).

Every export writes the motion on screen: it is the forward kinematics of the project's rig
(``EditorModel.rig_offsets``), so the BVH reproduces it to micrometres and the NPZ holds it as it is. MP4
steps the clock through every frame (the display controller's ``seek_frame``) while the model renders the video
(``EditorModel.set_rendering``: the motion itself with the video's overlays), and takes the viewport's picture of
each, offscreen (on the GUI thread: every VTK call stays there), with the camera framing the dancer in every
frame; it poses nothing itself (the viewport follows the model). The song is muxed with
``core.io.video.write_video``.
"""
from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from core.editing.display import Overlays
from core.editing.model import EditorModel
from core.io.bvh_export import positions_to_bvh
from core.io.npz import save_motion_npz


class ExportError(ValueError):
    """An export that cannot run; the message says why in the user's terms."""


def _motion(model: EditorModel) -> np.ndarray:
    if model.motion is None or model.skeleton is None:
        raise ExportError("there is no motion to export yet: generate a dance first")
    return model.motion


def export_bvh(model: EditorModel, path: str | Path):
    return positions_to_bvh(_motion(model), model.skeleton, model.fps, path, rest_offsets=model.rig_offsets)


def export_npz(model: EditorModel, path: str | Path) -> Path:
    m = _motion(model)
    meta = {"checkpoint": model.checkpoint_path, "settings": model.settings.to_dict(),
            "audio": model.audio.path if model.audio is not None else None}
    return save_motion_npz(path, m, model.fps, model.skeleton, **meta)


# --- video -----------------------------------------------------------------------------------------
VIDEO_SIZES = {"720p": (1280, 720), "1080p": (1920, 1080), "viewport": None}   # None: the viewport's own size


@dataclass(frozen=True)
class VideoOptions:
    """How an MP4 is rendered: its size (a key of :data:`VIDEO_SIZES`) and the overlays drawn with the dancer."""

    size: str = "720p"
    keyframes: bool = False       # the pinned keyframes' poses as ghosts
    candidates: bool = False      # the other candidates as ghosts
    trail: bool = False           # the root's path on the floor

    def __post_init__(self):
        if self.size not in VIDEO_SIZES:
            raise ExportError(f"unknown video size {self.size!r}; choose one of {', '.join(VIDEO_SIZES)}")

    @property
    def overlays(self) -> Overlays:
        return Overlays(keyframes=self.keyframes, candidates=self.candidates, trail=self.trail)


def render_frames(viewport, model: EditorModel, options: VideoOptions,
                  progress: Callable[[int, int], bool] | None = None,
                  seek: Callable[[int], None] | None = None) -> Iterator[np.ndarray]:
    """Step the clock through every frame (``seek(frame)``: the display controller's ``seek_frame``, else the
    model's ``set_playhead``) while ``model`` renders the video (its overlays; the motion itself, neither a
    preview nor a live take), and yield ``viewport``'s picture of each at the options' size; ``progress(i, n)``
    False stops early. The viewport follows the model (its ``watch``); the camera frames the dancer from the first
    frame on (``reframe``), whatever the view showed before. Closing the iterator ends the rendering."""
    if not viewport.can_render:
        raise ExportError(f"video export needs the 3D view, which is unavailable here (no OpenGL): {viewport.reason}")
    n = len(_motion(model))
    seek = seek or model.set_playhead
    with viewport.rendering_at(VIDEO_SIZES[options.size]):
        model.set_rendering(options.overlays)
        try:
            for i in range(n):
                if progress is not None and progress(i, n) is False:
                    raise ExportError("video export cancelled")
                seek(i)
                if i == 0:
                    viewport.reframe()
                yield np.ascontiguousarray(viewport.screenshot()[..., :3], dtype=np.uint8)
        finally:
            model.set_rendering(None)


def export_mp4(model: EditorModel, viewport, path: str | Path,
               progress: Callable[[int, int], bool] | None = None, options: VideoOptions = VideoOptions(),
               seek: Callable[[int], None] | None = None) -> Path:
    """Render the shown motion with the song into an MP4 (:func:`render_frames`). The clock goes back to the frame
    it was on, the view's camera to where it was, and the view shows what it showed (it follows the model)."""
    from core.io.video import write_video
    _motion(model)
    audio = model.audio.path if model.audio is not None and model.audio.path else None
    if audio is not None and not Path(audio).is_file():
        raise ExportError(f"the song {Path(audio).name} is no longer at {Path(audio).parent} (moved or deleted); "
                          "open it again to export the video with music")
    seek = seek or model.set_playhead
    before, camera = model.current_frame, viewport.camera_state()
    frames = render_frames(viewport, model, options, progress, seek)
    try:
        return write_video(frames, model.fps, path, audio_path=audio)
    finally:
        frames.close()                 # the model renders no more: the view shows the window's overlays again
        seek(before)
        viewport.set_camera_state(camera)
