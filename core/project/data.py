"""The project data model (:class:`Project` and its parts) and the checks that save and load share."""
from __future__ import annotations

import hashlib
import os
import uuid
from dataclasses import dataclass, field

import numpy as np

from core.editing.history import HistoryEntry  # the editor's one HistoryEntry type is what the file stores
from core.editing.pins import PIN_KINDS, Pin  # the editor's one Pin type is what the file stores
from core.skeleton import Skeleton

SCHEMA_VERSION = 1
FORMAT_NAME = "mofusion-project"
PROJECT_SUFFIX = ".mofusion"


class ProjectError(ValueError):
    """A project file that cannot be opened or saved; the message names the problem."""


class AudioMismatchWarning(UserWarning):
    """The audio chosen for a project is not the file it was made with."""


# --- the data model -----------------------------------------------------------------------------

@dataclass
class AudioRef:
    path: str
    sha256: str | None = None
    duration: float | None = None     # seconds


@dataclass
class ModelRef:
    checkpoint: str
    config_sha256: str | None = None


def _new_id() -> str:
    return uuid.uuid4().hex


@dataclass(eq=False)
class Project:
    motion: np.ndarray                      # (N, J, 3) float32 metres
    fps: float
    skeleton: Skeleton
    audio: AudioRef | None = None
    model: ModelRef | None = None
    seed: int | None = None
    settings: dict = field(default_factory=dict)   # sampler, steps, guidance, length, candidates, enforcement...
    pins: list[Pin] = field(default_factory=list)
    candidates: list[np.ndarray] = field(default_factory=list)
    history: list[HistoryEntry] = field(default_factory=list)
    text_prompt: str = ""
    id: str = field(default_factory=_new_id)
    schema_version: int = SCHEMA_VERSION
    missing_audio: str | None = None        # set by load_project when the audio file is not found; not saved
    # (J, 3) float64 bone offsets of the rig the motion is the forward kinematics of (None: not known)
    rig_offsets: np.ndarray | None = None
    # the user's correction of the song's tempo (core.editing.tempo.TempoCorrection.to_dict()); None: as tracked
    tempo: dict | None = None

    @property
    def n_frames(self) -> int:
        return int(np.asarray(self.motion).shape[0])


# --- helpers ------------------------------------------------------------------------------------

def file_sha256(path: str | os.PathLike) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _is_int(v) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, bool)


def _is_number(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)


def _check_motion_array(a, what: str, n_joints: int, n_frames: int | None = None) -> np.ndarray:
    a = np.asarray(a)
    if a.dtype.kind not in "biuf":
        raise ProjectError(f"{what} must hold numbers, not {a.dtype}")
    if a.ndim != 3 or a.shape[1] != n_joints or a.shape[2] != 3:
        raise ProjectError(f"{what} has shape {a.shape}; expected (frames, {n_joints}, 3)")
    if n_frames is not None and a.shape[0] != n_frames:
        raise ProjectError(f"{what} has {a.shape[0]} frames; expected {n_frames}")
    if not np.all(np.isfinite(a)):
        raise ProjectError(f"{what} contains NaN or infinite values")
    return a.astype(np.float32, copy=False)


def _check_pin(i: int, kind, start, end, joints, shape, n: int, j: int) -> None:
    """A pin's fields against a motion of ``n`` frames and ``j`` joints (also run on the declared shape of its
    values before they are read)."""
    if kind not in PIN_KINDS:
        raise ProjectError(f"pin {i} has kind {kind!r}; expected one of {', '.join(PIN_KINDS)}")
    if not (_is_int(start) and _is_int(end)) or start >= end:
        raise ProjectError(f"pin {i} covers frames {start}-{end}, which is not a range of frames")
    if start < 0 or end > n:
        raise ProjectError(f"pin {i} covers frames {start}-{end} but the motion has {n} frames")
    if not joints or not all(_is_int(q) and 0 <= q < j for q in joints):
        raise ProjectError(f"pin {i} names joints {list(joints)!r}; expected joint numbers 0-{j - 1}")
    want = (end - start, len(joints), 3)
    if tuple(shape) != want:
        raise ProjectError(f"pin {i} holds values of shape {tuple(shape)}; expected {want}")


def _check_rig_offsets(shape, n_joints: int) -> None:
    if tuple(shape) != (n_joints, 3):
        raise ProjectError(f"the rig offsets have shape {tuple(shape)}; expected ({n_joints}, 3)")


def _validate(project: Project) -> None:
    """Consistency checks shared by save and load; messages count pins and candidates from 1."""
    if not isinstance(project.skeleton, Skeleton):
        raise ProjectError("the project has no valid skeleton")
    j = project.skeleton.n_joints
    motion = _check_motion_array(project.motion, "the motion", j)
    n = motion.shape[0]
    if n < 1:
        raise ProjectError("the motion has no frames")
    if not _is_number(project.fps) or not float(project.fps) > 0:
        raise ProjectError(f"fps must be a positive number, not {project.fps!r}")
    if project.seed is not None and not _is_int(project.seed):
        raise ProjectError(f"the seed must be a whole number, not {project.seed!r}")
    if not isinstance(project.settings, dict):
        raise ProjectError("the settings must be a dictionary")
    if not isinstance(project.text_prompt, str):
        raise ProjectError("the text prompt must be text")
    for i, pin in enumerate(project.pins, start=1):
        if not isinstance(pin, Pin):
            raise ProjectError(f"pin {i} is not a Pin")
        v = np.asarray(pin.values)
        _check_pin(i, pin.kind, pin.start, pin.end, pin.joints, v.shape, n, j)
        if v.dtype.kind not in "biuf":
            raise ProjectError(f"pin {i} holds values of shape {v.shape}; expected "
                               f"{(pin.end - pin.start, len(pin.joints), 3)}")
        if not np.all(np.isfinite(v)):
            raise ProjectError(f"pin {i} contains NaN or infinite values")
    for i, c in enumerate(project.candidates, start=1):
        _check_motion_array(c, f"candidate {i}", j)
    if project.rig_offsets is not None:
        _check_rig_offsets(np.shape(project.rig_offsets), j)
        if not np.all(np.isfinite(project.rig_offsets)):
            raise ProjectError("the rig offsets contain NaN or infinite values")
    if project.tempo is not None:
        from core.editing.tempo import TempoCorrection, TempoError
        try:
            TempoCorrection.from_dict(project.tempo)
        except TempoError as e:
            raise ProjectError(f"the song's tempo correction is invalid: {e}") from None
    for i, h in enumerate(project.history, start=1):
        if not isinstance(h, HistoryEntry):
            raise ProjectError(f"history entry {i} is not a HistoryEntry")
        _check_motion_array(h.motion, f"history entry {i}", j)
        if not isinstance(h.settings, dict):
            raise ProjectError(f"history entry {i}: its settings must be a dictionary")
        if not _is_number(h.timestamp):
            raise ProjectError(f"history entry {i}: its timestamp must be a number")
