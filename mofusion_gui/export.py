"""Exports of the editor's model: BVH, NPZ and MP4 (the project mapping is :mod:`core.project.mapping`).

Every export writes the motion on screen: it is the forward kinematics of the project's rig
(``EditorModel.rig_offsets``), so the BVH reproduces it to micrometres and the NPZ holds it as it is. MP4
renders the viewport offscreen frame by frame (on the GUI thread: every VTK call stays there), with the
camera framing the dancer in every frame, and muxes the song with ``core.io.video.write_video``.
"""
from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from core.editing.display import ghost_poses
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


def render_frames(viewport, model: EditorModel, options: VideoOptions,
                  progress: Callable[[int, int], bool] | None = None) -> Iterator[np.ndarray]:
    """Pose the viewport at every frame, at the options' size and with their overlays, and yield its picture;
    ``progress(i, n)`` False stops early. The camera frames the dancer from the first frame on (``reframe``),
    whatever the view showed before."""
    if not viewport.can_render:
        raise ExportError(f"video export needs the 3D view, which is unavailable here (no OpenGL): {viewport.reason}")
    motion = _motion(model)
    n = len(motion)
    with viewport.rendering_at(VIDEO_SIZES[options.size]):
        viewport.set_trail(motion[:, 0].astype(np.float64) if options.trail and n >= 2 else None)
        for i in range(n):
            if progress is not None and progress(i, n) is False:
                raise ExportError("video export cancelled")
            viewport.set_pose(motion[i])
            viewport.set_ghosts(ghost_poses(model, i, keyframes=options.keyframes, candidates=options.candidates))
            if i == 0:
                viewport.reframe()
            yield np.ascontiguousarray(viewport.screenshot()[..., :3], dtype=np.uint8)


def export_mp4(model: EditorModel, viewport, path: str | Path,
               progress: Callable[[int, int], bool] | None = None, options: VideoOptions = VideoOptions()) -> Path:
    """Render the shown motion with the song into an MP4. The view's pose and camera are given back after; its
    overlays are the caller's to redraw (``DisplayController.redraw``)."""
    from core.io.video import write_video
    _motion(model)
    audio = model.audio.path if model.audio is not None and model.audio.path else None
    if audio is not None and not Path(audio).is_file():
        raise ExportError(f"the song {Path(audio).name} is no longer at {Path(audio).parent} (moved or deleted); "
                          "open it again to export the video with music")
    before, camera = viewport.pose, viewport.camera_state()
    try:
        return write_video(render_frames(viewport, model, options, progress), model.fps, path, audio_path=audio)
    finally:
        if before is not None:
            viewport.set_pose(before)
        viewport.set_camera_state(camera)
