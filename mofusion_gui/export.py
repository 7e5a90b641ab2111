"""Exports and project (de)serialisation between the editor's model and ``core.io``'s files.

Every export writes the motion on screen: it is the forward kinematics of the project's rig
(``EditorModel.rig_offsets``), so the BVH reproduces it to micrometres and the NPZ holds it as it is. MP4
renders the viewport offscreen frame by frame (on the GUI thread: every VTK call stays there), with the
camera framing the dancer in every frame, and muxes the song with ``core.io.video.write_video``.
"""
from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from core.editing.model import EditorModel, MotionState
from core.editing.pins import Pins
from core.editing.settings import GenerationSettings
from core.editing.tempo import TempoCorrection
from core.io import project as project_io
from core.io.bvh_export import positions_to_bvh
from core.io.npz import save_motion_npz

from .controllers.display import ghost_poses

# a stored motion within this of its stored rig's forward kinematics is that rig's (float32 positions of
# float64 offsets differ by about 1e-7 m); farther, the file was edited and the motion is refitted
RIG_TOLERANCE_M = 1e-4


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
    if not hasattr(viewport, "screenshot"):
        raise ExportError("video export needs the 3D view, which is unavailable here (no OpenGL): "
                          f"{getattr(viewport, 'reason', 'no OpenGL context')}")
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
    before = viewport.pose if hasattr(viewport, "pose") else None
    camera = viewport.camera_state() if hasattr(viewport, "camera_state") else None
    try:
        return write_video(render_frames(viewport, model, options, progress), model.fps, path, audio_path=audio)
    finally:
        if before is not None:
            viewport.set_pose(before)
        if camera is not None:
            viewport.set_camera_state(camera)


# --- projects -------------------------------------------------------------------------------------
def to_project(model: EditorModel, project_id: str | None = None,
               song: project_io.AudioRef | None = None) -> project_io.Project:
    """The model as a project; ``song`` is the project's song reference while no song is loaded (its file
    is loading, missing or unreadable), so a save never drops or replaces it."""
    m = _motion(model)
    settings = model.settings.to_dict()
    audio = song if model.audio is None else None
    if model.audio is not None and model.audio.path:
        sha = project_io.file_sha256(model.audio.path) if Path(model.audio.path).is_file() else None
        audio = project_io.AudioRef(path=str(Path(model.audio.path).resolve()), sha256=sha,
                                    duration=model.audio.duration)
    ref = project_io.ModelRef(checkpoint=str(model.checkpoint_path)) if model.checkpoint_path else None
    history = [h for h in model.history if h.motion is not None]
    kw = {"id": project_id} if project_id else {}
    return project_io.Project(motion=np.asarray(m), fps=model.fps, skeleton=model.skeleton, audio=audio,
                              model=ref, seed=int(model.settings.seed), settings=settings,
                              pins=list(model.pins.for_motion(m).items),
                              candidates=[np.asarray(c) for c in model.candidates], history=history,
                              text_prompt=model.settings.text, rig_offsets=model.rig_offsets,
                              tempo=None if model.tempo_correction is None else model.tempo_correction.to_dict(),
                              **kw)


def apply_project(model: EditorModel, project: project_io.Project) -> None:
    """Put a loaded project's motion (on its rig), pins, candidates, settings and history into ``model``."""
    from core.rig import fit_rig
    if model.skeleton is not None and project.skeleton.n_joints != model.skeleton.n_joints:
        raise ExportError(f"this project's skeleton has {project.skeleton.n_joints} joints but the open model's "
                          f"has {model.skeleton.n_joints}: open the checkpoint it was made with")
    motion = np.asarray(project.motion, dtype=np.float32)
    stored = project.rig_offsets
    if stored is not None and fit_rig(motion, project.skeleton, offsets=stored).error_max_m < RIG_TOLERANCE_M:
        # the file holds the shown motion and its rig: both come back to the bit, whatever refitting would give
        fit, on_rig = None, True
    else:
        fit = fit_rig(np.asarray(motion, dtype=np.float64), project.skeleton)
        on_rig = fit.error_max_m < 1e-5
    offsets = stored if fit is None else fit.offsets
    # a motion on its rig already is kept to the bit; another (an older file, an edited one) moves onto its rig
    m = motion if on_rig else fit.positions.astype(np.float32)
    try:
        gs = GenerationSettings.from_dict({**project.settings, "text": project.text_prompt,
                                           **({"seed": project.seed} if project.seed is not None else {})})
    except (TypeError, ValueError):
        gs = GenerationSettings(text=project.text_prompt)
    cands = tuple(np.asarray(c, dtype=np.float32) for c in project.candidates)
    index = 0
    for k, c in enumerate(cands):
        if c.shape == m.shape and np.abs(c - np.asarray(project.motion)).max() < 1e-6:
            index = k
            break
    if cands and all(c.shape == m.shape for c in cands):
        if fit is not None:             # candidates of a refitted motion move onto the same rig
            cands = tuple(fit_rig(c, project.skeleton, offsets=offsets).positions.astype(np.float32)
                          for c in cands)
        cands = cands[:index] + (m,) + cands[index + 1:]
    else:
        cands = ()
    model.set_settings(gs)
    model.set_rig_offsets(offsets)
    model.restore_motion_state(MotionState(m, cands, index))
    model.set_pins(Pins(tuple(project.pins)))
    model.set_tempo_correction(None if project.tempo is None else TempoCorrection.from_dict(project.tempo))
    model.replace_history([dataclasses.replace(h, motion=np.asarray(h.motion, np.float32),
                                               seed=int(h.settings.get("seed", 0)))
                           for h in project.history])


def load(path: str | Path) -> project_io.Project:
    return project_io.load_project(path)


def relocate(project: project_io.Project, new_path: str | Path) -> tuple[bool, str | None]:
    """Point ``project`` at another audio file; ``(same file?, warning text or None)``."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", project_io.AudioMismatchWarning)
        same = project_io.relocate_audio(project, new_path)
    note = next((str(w.message) for w in caught if issubclass(w.category, project_io.AudioMismatchWarning)), None)
    return same, note
