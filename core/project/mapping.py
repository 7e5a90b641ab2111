"""The editor's model as a project file's contents and back (:mod:`core.project`), without Qt: what a save
writes, what an open or a restore puts into the model."""
from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import numpy as np

from core import project as project_io
from core.editing.model import EditorModel, MotionState
from core.editing.pins import Pins
from core.editing.settings import GenerationSettings
from core.editing.tempo import TempoCorrection

# a stored motion within this of its stored rig's forward kinematics is that rig's (float32 positions of
# float64 offsets differ by about 1e-7 m); farther, the file was edited and the motion is refitted
RIG_TOLERANCE_M = 1e-4


class ProjectMappingError(ValueError):
    """The model cannot become a project (no motion yet), or cannot take this one; the message says why."""


def _motion(model: EditorModel) -> np.ndarray:
    if model.motion is None or model.skeleton is None:
        raise ProjectMappingError("there is no motion to save yet: generate a dance first")
    return model.motion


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
                              model=ref, seed=int(model.settings.sampling.seed), settings=settings,
                              pins=list(model.pins.for_motion(m).items),
                              candidates=[np.asarray(c) for c in model.candidates], history=history,
                              text_prompt=model.settings.text, rig_offsets=model.rig_offsets,
                              tempo=None if model.tempo_correction is None else model.tempo_correction.to_dict(),
                              **kw)


def apply_project(model: EditorModel, project: project_io.Project) -> None:
    """Put a loaded project's motion (on its rig), pins, candidates, settings and history into ``model``."""
    from core.rig import fit_rig
    if model.skeleton is not None and project.skeleton.n_joints != model.skeleton.n_joints:
        raise ProjectMappingError(f"this project's skeleton has {project.skeleton.n_joints} joints but the open model's "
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
