"""Project files (``.mofusion``) that never lose work, and crash-recovery autosaves.

A ``.mofusion`` file is a zip archive (chosen over a folder so that a project is one file to mail,
back up or attach) holding:

* ``project.json``: everything small: schema version, audio reference, model reference, seed, settings,
  pins, text prompt, fps, skeleton, history settings and timestamps, and the *names* of the arrays;
* ``arrays.npz``: the motion, every pin's values, the candidates, the history motions and the rig's bone
  offsets (the motion is that rig's forward kinematics: stored, it reopens to the bit), as plain ``.npy``
  members. Nothing is ever pickled, and arrays are read with their headers checked first.

Saving is atomic: the new file is written beside the old one under a temporary name, fsynced and
renamed over it, and the previous version is kept as ``<file>.bak``. A crash or an error while saving
leaves the previous file untouched. Loading never raises anything but :class:`ProjectError` for a bad
file, whatever its bytes. A referenced audio file that is missing does not stop loading: the project
opens with ``missing_audio`` set so the app can offer to locate it (:func:`relocate_audio`).

Autosaves (:class:`AutosaveStore`) live in ``~/.local/state/mofusion/autosave`` (or
``$XDG_STATE_HOME/mofusion/autosave``, or ``$MOFUSION_AUTOSAVE_DIR``, or the folder given): one
``<id>.mofusion`` per open project and a ``<id>.lock`` naming the process that owns it. An autosave whose
owner is no longer running (killed, crashed, power cut) is offered back by :meth:`AutosaveStore.pending`.
"""
from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import socket
import sys
import time
import uuid
import warnings
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from core.editing.history import HistoryEntry  # the editor's one HistoryEntry type is what the file stores
from core.editing.pins import PIN_KINDS, Pin  # the editor's one Pin type is what the file stores
from core.io.atomic import WriteError, atomic_write, atomic_write_text
from core.io.bounded import BoundedZip, NpyHeader, open_regular, parse_json
from core.io.plain_json import json_safe
from core.limits import (PROJECT_CANDIDATES, PROJECT_FRAMES, PROJECT_HISTORY, PROJECT_PINS, SMALL_FILE_BYTES,
                         TEXT_CHARS, ZIP_TOTAL_BYTES, check_declared, check_regular_file)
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
    for i, h in enumerate(project.history, start=1):
        if not isinstance(h, HistoryEntry):
            raise ProjectError(f"history entry {i} is not a HistoryEntry")
        _check_motion_array(h.motion, f"history entry {i}", j)
        if not isinstance(h.settings, dict):
            raise ProjectError(f"history entry {i}: its settings must be a dictionary")
        if not _is_number(h.timestamp):
            raise ProjectError(f"history entry {i}: its timestamp must be a number")


# --- saving -------------------------------------------------------------------------------------

def _arrays_blob(arrays: dict[str, np.ndarray]) -> bytes:
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return buf.getvalue()


def _encode(project: Project, folder: Path) -> tuple[bytes, dict[str, np.ndarray]]:
    arrays: dict[str, np.ndarray] = {"motion": np.asarray(project.motion, dtype=np.float32)}
    doc: dict = {
        "format": FORMAT_NAME,
        "schema_version": SCHEMA_VERSION,
        "id": project.id,
        "saved_at": time.time(),
        "fps": float(project.fps),
        "skeleton": project.skeleton.to_dict(),
        "seed": None if project.seed is None else int(project.seed),
        "settings": project.settings,
        "text_prompt": project.text_prompt,
        "audio": None,
        "model": None,
        "motion": "motion",
        "pins": [],
        "candidates": [],
        "history": [],
    }
    if project.audio is not None:
        a = project.audio
        rel = None
        with contextlib.suppress(ValueError):
            rel = os.path.relpath(os.path.abspath(a.path), folder)
        doc["audio"] = {"path": str(a.path), "relative_path": rel, "sha256": a.sha256,
                        "duration": None if a.duration is None else float(a.duration)}
    if project.model is not None:
        doc["model"] = {"checkpoint": str(project.model.checkpoint), "config_sha256": project.model.config_sha256}
    if project.rig_offsets is not None:
        arrays["rig_offsets"] = np.asarray(project.rig_offsets, dtype=np.float64)
        doc["rig_offsets"] = "rig_offsets"
    for i, pin in enumerate(project.pins):
        name = f"pin_{i}"
        arrays[name] = np.asarray(pin.values, dtype=np.float32)
        doc["pins"].append({"kind": pin.kind, "frames": [int(pin.start), int(pin.end)],
                            "joints": [int(q) for q in pin.joints], "values": name, "group": str(pin.group)})
    for i, c in enumerate(project.candidates):
        name = f"candidate_{i}"
        arrays[name] = np.asarray(c, dtype=np.float32)
        doc["candidates"].append(name)
    for i, h in enumerate(project.history):
        name = f"history_{i}"
        arrays[name] = np.asarray(h.motion, dtype=np.float32)
        doc["history"].append({"motion": name, "settings": h.settings, "timestamp": float(h.timestamp),
                               "note": h.note})
    try:
        text = json.dumps(json_safe(doc, what="the project"), indent=1, allow_nan=False)
    except (TypeError, ValueError) as e:
        raise ProjectError(f"the project settings cannot be saved: {e}") from None
    return text.encode("utf-8"), arrays


def _write_archive(f, project_json: bytes, arrays: dict[str, np.ndarray]) -> None:
    with zipfile.ZipFile(f, "w") as z:
        z.writestr("project.json", project_json, compress_type=zipfile.ZIP_DEFLATED)
        z.writestr("arrays.npz", _arrays_blob(arrays), compress_type=zipfile.ZIP_STORED)


def save_project(project: Project, path: str | os.PathLike, backup: bool = True) -> Path:
    """Save atomically; the previous file (if any) is kept as ``<path>.bak`` when ``backup``."""
    path = Path(path)
    _validate(project)
    project_json, arrays = _encode(project, path.parent.resolve())
    if not path.parent.is_dir():
        raise ProjectError(f"cannot save {path}: the folder {path.parent} does not exist")
    try:
        with atomic_write(path, "wb", backup=Path(str(path) + ".bak") if backup else None) as f:
            _write_archive(f, project_json, arrays)
    except WriteError as e:
        raise ProjectError(str(e)) from e
    except OSError as e:
        raise ProjectError(f"cannot save {path}: {e.strerror or e}") from e
    return path


# --- loading ------------------------------------------------------------------------------------

class _Arrays:
    """The .npy members of arrays.npz, read in two phases: every requested header (and shape) is checked
    first, then the data is read, after a verification pass when the members declare far more than the
    archive holds, so a damaged or inflated project is refused before its arrays are allocated."""

    def __init__(self, z: BoundedZip):
        self.z = z
        self._names = {n[:-4] for n in z.names() if n.endswith(".npy")}
        self._requests: list[tuple[str, str, NpyHeader]] = []
        self._by_name: dict[str, str] = {}

    def request(self, name, what: str, check=None) -> int:
        """Check the array ``name``'s header now (``check(shape)`` may refuse it); returns a ticket for
        :meth:`read`."""
        if not isinstance(name, str):
            raise ProjectError(f"project.json names {what} by {name!r}, which is not an array name")
        if name not in self._names:
            raise ProjectError(f"arrays.npz lacks the array {name!r} ({what})")
        if name in self._by_name:
            raise ProjectError(f"project.json names the array {name!r} twice ({self._by_name[name]} and {what})")
        self._by_name[name] = what
        h = self.z.npy_header(name + ".npy", f"the array {name!r} ({what})")
        if check is not None:
            check(h.shape)
        self._requests.append((name, what, h))
        return len(self._requests) - 1

    def shape(self, ticket: int) -> tuple[int, ...]:
        return self._requests[ticket][2].shape

    def read(self) -> list[np.ndarray]:
        members = [name + ".npy" for name, _, _ in self._requests]
        verify = self.z.needs_verification(members)
        if verify:
            for name, what, h in self._requests:
                self.z.verify_npy(name + ".npy", f"the array {name!r} ({what})", h)
        return [self.z.read_npy(name + ".npy", f"the array {name!r} ({what})", h, verify=False)
                for name, what, h in self._requests]


def _motion_shape(what: str, n_joints: int, n_frames: int | None = None):
    def check(shape):
        if len(shape) != 3 or shape[1] != n_joints or shape[2] != 3:
            raise ProjectError(f"{what} has shape {shape}; expected (frames, {n_joints}, 3)")
        if n_frames is not None and shape[0] != n_frames:
            raise ProjectError(f"{what} has {shape[0]} frames; expected {n_frames}")
        check_declared(shape[0], PROJECT_FRAMES, f"the frame count of {what}", ProjectError, "frames")
    return check


def _get(d: dict, key: str, types, what: str, optional: bool = False):
    if key not in d:
        if optional:
            return None
        raise ProjectError(f"project.json lacks {what} ({key!r})")
    v = d[key]
    if optional and v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, types):
        raise ProjectError(f"project.json: {what} ({key!r}) has the wrong type ({type(v).__name__})")
    return v


def _count(items: list, limit: int, what: str) -> list:
    check_declared(len(items), limit, f"the number of {what} in project.json", ProjectError)
    return items


def _decode(doc, arrays: _Arrays, folder: Path) -> Project:
    if not isinstance(doc, dict):
        raise ProjectError("project.json must hold a JSON object")
    if doc.get("format") != FORMAT_NAME:
        raise ProjectError("project.json is not a MoFusion project description")
    version = doc.get("schema_version")
    if not _is_int(version):
        raise ProjectError(f"project.json has no valid schema_version ({version!r})")
    if version > SCHEMA_VERSION:
        raise ProjectError(f"this project was saved by a newer MoFusion (schema {version}); this version reads "
                           f"up to {SCHEMA_VERSION}: upgrade MoFusion Studio to open it")
    if version < 1:
        raise ProjectError(f"project.json has an unknown schema_version {version}")
    try:
        skeleton = Skeleton.from_dict(_get(doc, "skeleton", dict, "the skeleton"))
    except (ValueError, TypeError, KeyError, AttributeError) as e:
        raise ProjectError(f"project.json: the skeleton is invalid ({e})") from None
    j = skeleton.n_joints
    fps = _get(doc, "fps", (int, float), "the frame rate")
    text_prompt = _get(doc, "text_prompt", str, "the text prompt")
    check_declared(len(text_prompt), TEXT_CHARS, "the text prompt's length", ProjectError, "characters")
    # every array's header is checked (phase 1) before any array is read (phase 2)
    motion_t = arrays.request(_get(doc, "motion", str, "the motion array name"), "the motion",
                              _motion_shape("the motion", j))
    n_frames = arrays.shape(motion_t)[0]
    rig_name = _get(doc, "rig_offsets", str, "the rig offsets array name", optional=True)
    rig_t = None if rig_name is None else arrays.request(rig_name, "the rig offsets",
                                                         lambda shape: _check_rig_offsets(shape, j))

    pin_specs = []
    for i, p in enumerate(_count(_get(doc, "pins", list, "the pins"), PROJECT_PINS, "pins"), start=1):
        if not isinstance(p, dict):
            raise ProjectError(f"project.json: pin {i} is not an object")
        frames = _get(p, "frames", list, f"pin {i}'s frames")
        if len(frames) != 2 or not all(_is_int(x) for x in frames):
            raise ProjectError(f"project.json: pin {i}'s frames must be [start, end]")
        joints = _get(p, "joints", list, f"pin {i}'s joints")
        if not all(_is_int(q) for q in joints):
            raise ProjectError(f"project.json: pin {i}'s joints must be joint numbers")
        kind = _get(p, "kind", str, f"pin {i}'s kind")

        def pin_check(shape, i=i, kind=kind, frames=frames, joints=joints):
            _check_pin(i, kind, frames[0], frames[1], joints, shape, n_frames, j)
        group = _get(p, "group", str, f"pin {i}'s group", optional=True)
        pin_specs.append((kind, frames, joints, arrays.request(p.get("values"), f"pin {i}'s values", pin_check),
                          group))
    candidate_t = [arrays.request(name, f"candidate {i}", _motion_shape(f"candidate {i}", j))
                   for i, name in enumerate(_count(_get(doc, "candidates", list, "the candidates"),
                                                   PROJECT_CANDIDATES, "candidates"), start=1)]
    history_specs = []
    for i, h in enumerate(_count(_get(doc, "history", list, "the history"), PROJECT_HISTORY, "history entries"),
                          start=1):
        if not isinstance(h, dict):
            raise ProjectError(f"project.json: history entry {i} is not an object")
        history_specs.append((arrays.request(h.get("motion"), f"history entry {i}",
                                             _motion_shape(f"history entry {i}", j)),
                              _get(h, "settings", dict, f"history entry {i}'s settings"),
                              _get(h, "timestamp", (int, float), f"history entry {i}'s timestamp"),
                              _get(h, "note", str, f"history entry {i}'s note", optional=True) or ""))

    audio = None
    missing = None
    a = _get(doc, "audio", dict, "the audio", optional=True)
    if a is not None:
        apath = _get(a, "path", str, "the audio path")
        sha = _get(a, "sha256", str, "the audio hash", optional=True)
        dur = _get(a, "duration", (int, float), "the audio duration", optional=True)
        rel = _get(a, "relative_path", str, "the relative audio path", optional=True)
        found = None
        for candidate in ([apath] + ([str(folder / rel)] if rel else [])):
            with contextlib.suppress(OSError, ValueError):
                if Path(candidate).is_file():
                    found = candidate
                    break
        audio = AudioRef(path=found or apath, sha256=sha, duration=dur)
        if found is None:
            missing = apath
    model = None
    m = _get(doc, "model", dict, "the model", optional=True)
    if m is not None:
        model = ModelRef(checkpoint=_get(m, "checkpoint", str, "the checkpoint path"),
                         config_sha256=_get(m, "config_sha256", str, "the config hash", optional=True))
    seed = _get(doc, "seed", int, "the seed", optional=True)
    pid = _get(doc, "id", str, "the project id", optional=True) or _new_id()
    settings = _get(doc, "settings", dict, "the settings")

    data = arrays.read()
    # files before the group was kept in each pin listed the groups in settings["pin_groups"]
    old_groups = settings.pop("pin_groups", None)
    old_groups = old_groups if isinstance(old_groups, list) else []
    pins = [Pin(kind=kind, start=frames[0], end=frames[1], joints=list(joints), values=data[t],
                group=group if group is not None else str(old_groups[i]) if i < len(old_groups) else "")
            for i, (kind, frames, joints, t, group) in enumerate(pin_specs)]
    history = [HistoryEntry(motion=data[t], settings=hs, timestamp=ts, note=note)
               for t, hs, ts, note in history_specs]
    project = Project(motion=data[motion_t], fps=float(fps), skeleton=skeleton, audio=audio, model=model,
                      seed=seed, settings=settings, pins=pins, candidates=[data[t] for t in candidate_t],
                      history=history, text_prompt=text_prompt, id=pid, schema_version=version,
                      missing_audio=missing, rig_offsets=None if rig_t is None else data[rig_t])
    _validate(project)
    project.motion = np.asarray(project.motion, dtype=np.float32)
    return project


def load_project(path: str | os.PathLike) -> Project:
    """Open a ``.mofusion`` file. Any problem with the file raises :class:`ProjectError`, nothing else.

    Declared sizes are checked against :mod:`core.limits` before anything is allocated (see
    :mod:`core.io.bounded`), so a damaged or hostile file is refused in bounded memory and time.
    """
    path = Path(path)
    try:
        return _load(path)
    except ProjectError as e:
        raise ProjectError(f"cannot open {path.name}: {e}") from None
    except (MemoryError, RecursionError):
        raise ProjectError(f"cannot open {path.name}: the file is damaged (its contents are impossibly large "
                           "or deeply nested)") from None
    except Exception as e:  # a damaged file must never crash the app with a stray exception type
        raise ProjectError(f"cannot open {path.name}: the file is damaged ({type(e).__name__}: {e})") from e


def _load(path: Path) -> Project:
    check_regular_file(path, "the file", ProjectError)     # a FIFO or a device is refused before it is opened

    def not_a_project(msg: str) -> ProjectError:
        if msg.startswith("the project file is not a zip archive"):
            msg = "it is not a MoFusion project (not a zip archive, or its end is cut off)"
        return ProjectError(msg)
    with BoundedZip(path, "the project file", not_a_project) as z:
        names = set(z.names())
        for required in ("project.json", "arrays.npz"):
            if required not in names:
                raise ProjectError(f"the archive has no {required}; it is not a MoFusion project or it is damaged")
        doc = parse_json(z.read_bytes("project.json", "project.json", SMALL_FILE_BYTES), "project.json",
                         ProjectError)
        source = z.member_source("arrays.npz", "arrays.npz", ZIP_TOTAL_BYTES)
        with BoundedZip(source, "arrays.npz", ProjectError) as inner:
            return _decode(doc, _Arrays(inner), path.parent.resolve())


def relocate_audio(project: Project, new_path: str | os.PathLike) -> bool:
    """Point the project at ``new_path``; True if it is the file the project was made with.

    A different file is accepted (the user may have re-encoded the song) but raises an
    :class:`AudioMismatchWarning`, and its hash replaces the stored one.
    """
    new_path = Path(new_path)
    check_regular_file(new_path, f"the audio file {new_path}", ProjectError)
    digest = file_sha256(new_path)
    old = project.audio
    matches = old is None or old.sha256 is None or old.sha256 == digest
    if not matches:
        warnings.warn(AudioMismatchWarning(
            f"{new_path.name} is not the audio this project was made with (its contents differ): "
            "beats and timing may not line up"), stacklevel=2)
    project.audio = AudioRef(path=str(new_path), sha256=digest,
                             duration=old.duration if (old is not None and matches) else None)
    project.missing_audio = None
    return matches


# --- autosave -----------------------------------------------------------------------------------

def default_autosave_dir() -> Path:
    env = os.environ.get("MOFUSION_AUTOSAVE_DIR")
    if env:
        return Path(env)
    state = os.environ.get("XDG_STATE_HOME") or os.path.join(os.path.expanduser("~"), ".local", "state")
    return Path(state) / "mofusion" / "autosave"


def _proc_stat(pid: int) -> list[str]:
    """Linux: the fields of ``/proc/<pid>/stat`` after the command name (field 3 on), [] where unreadable."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return []
    return stat[stat.rfind(")") + 2:].split()     # the name, in parentheses, may hold spaces


def _process_start_token(pid: int) -> str | None:
    """Linux: the process start time in clock ticks, to tell a reused pid from the original process."""
    fields = _proc_stat(pid)
    return fields[19] if len(fields) > 19 else None


def _process_state(pid: int) -> str | None:
    fields = _proc_stat(pid)
    return fields[0] if fields else None


def _pid_running(pid: int) -> bool:
    if pid <= 0:
        return False
    if sys.platform == "win32":
        import ctypes
        kernel32 = ctypes.windll.kernel32
        handle = kernel32.OpenProcess(0x1000, False, pid)  # PROCESS_QUERY_LIMITED_INFORMATION
        if not handle:
            return False
        try:
            code = ctypes.c_ulong()
            return bool(kernel32.GetExitCodeProcess(handle, ctypes.byref(code))) and code.value == 259
        finally:
            kernel32.CloseHandle(handle)
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OSError:
        return False
    return _process_state(pid) not in ("Z", "X")    # a killed child not yet reaped is a zombie: dead


@dataclass(frozen=True)
class AutosaveEntry:
    """A recoverable autosave: left by a session that did not exit cleanly, or ``kept`` by one that closed
    with unsaved work."""

    id: str
    path: Path
    saved_at: float             # modification time, seconds since the epoch
    pid: int | None             # the process that wrote it, if known
    label: str | None = None    # what the work is, as its session named it (e.g. "dance.mofusion")
    project_path: str | None = None     # the project file the work belongs to, if it had one
    kept: bool = False          # kept by a clean exit (True) or left behind by a crash (False)


class AutosaveStore:
    """Crash-recovery copies of open projects, one file per project id.

    Each ``<id>.lock`` names the process that owns the autosave and what the work is (``label``,
    ``project_path``); a clean exit drops the autosaves of saved work and marks those of unsaved work as kept,
    so the next launch can tell unsaved work that was kept from a crash."""

    def __init__(self, folder: str | os.PathLike | None = None):
        self.folder = Path(folder) if folder is not None else default_autosave_dir()
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise ProjectError(f"cannot create the autosave folder {self.folder}: {e.strerror or e}") from None
        self._locked: dict[str, dict] = {}      # autosaves this session owns -> what their work is
        self._lock_info = {"pid": os.getpid(), "host": socket.gethostname(),
                           "start": _process_start_token(os.getpid())}

    def path(self, project_id: str) -> Path:
        if not project_id or any(c in project_id for c in "/\\:") or project_id.startswith("."):
            raise ProjectError(f"{project_id!r} is not a valid project id")
        return self.folder / f"{project_id}{PROJECT_SUFFIX}"

    def _lock_path(self, project_id: str) -> Path:
        return self.folder / f"{project_id}.lock"

    def _write_lock(self, project_id: str, info: dict) -> None:
        try:
            atomic_write_text(self._lock_path(project_id), json.dumps(info))
        except OSError as e:
            raise ProjectError(str(e) if isinstance(e, WriteError) else
                               f"cannot write the autosave lock in {self.folder}: {e.strerror or e}") from e

    def _own(self, project_id: str, about: dict) -> None:
        if self._locked.get(project_id) != about:
            self._write_lock(project_id, {**self._lock_info, **about})
            self._locked[project_id] = about

    def write(self, project: Project, label: str | None = None, project_path: str | None = None) -> Path:
        """Autosave ``project`` atomically (no backup copy) and mark it as owned by this process; ``label``
        says what the work is (the next launch names it), ``project_path`` the project file it belongs to."""
        target = self.path(project.id)
        self._own(project.id, {"label": label, "project_path": project_path})
        return save_project(project, target, backup=False)

    def adopt(self, entry: AutosaveEntry) -> None:
        """Own a recovered autosave: this session's clean exit then drops or keeps it like its own."""
        self._own(entry.id, {"label": entry.label, "project_path": entry.project_path})

    def _read_lock(self, project_id: str) -> dict | None:
        try:
            with open_regular(self._lock_path(project_id), "the lock", ProjectError) as f:
                info = json.loads(f.read(4096))     # a lock is a few dozen bytes: read no more than this
        except (OSError, ValueError, RecursionError):
            return None
        return info if isinstance(info, dict) else None

    def _owner_alive(self, info: dict | None) -> tuple[bool, int | None]:
        try:
            pid = int(info["pid"])
        except (KeyError, TypeError, ValueError):
            return False, None      # no lock, an unreadable one or a kept one: nobody owns it
        if info.get("host") not in (None, self._lock_info["host"]):
            return True, pid        # another machine's process cannot be checked: leave its files alone
        if pid == os.getpid():
            return True, pid
        if not _pid_running(pid):
            return False, pid
        start = info.get("start")
        if start is not None and _process_start_token(pid) not in (None, start):
            return False, pid       # the pid was reused by an unrelated process
        return True, pid

    def pending(self) -> list[AutosaveEntry]:
        """Autosaves whose session is gone (crashed, killed, or closed keeping unsaved work), newest first."""
        out = []
        for f in self.folder.glob(f"*{PROJECT_SUFFIX}"):
            if f.name.startswith("."):
                continue            # a temporary file of an interrupted write
            pid_ = f.name[: -len(PROJECT_SUFFIX)]
            info = self._read_lock(pid_)
            alive, owner = self._owner_alive(info)
            if alive:
                continue
            info = info or {}
            text = {k: info.get(k) if isinstance(info.get(k), str) else None for k in ("label", "project_path")}
            with contextlib.suppress(OSError):
                out.append(AutosaveEntry(id=pid_, path=f, saved_at=f.stat().st_mtime, pid=owner,
                                         kept=info.get("kept") is True, **text))
        return sorted(out, key=lambda e: e.saved_at, reverse=True)

    def recover(self, project_id: str) -> Project:
        """Load an autosave (raises :class:`ProjectError` if it is damaged)."""
        return load_project(self.path(project_id))

    def discard(self, project_id: str) -> None:
        """Delete an autosave and its lock."""
        for p in (self.path(project_id), self._lock_path(project_id)):
            with contextlib.suppress(FileNotFoundError):
                p.unlink()
        self._locked.pop(project_id, None)

    def close(self, discard: bool = True, keep=()) -> None:
        """A clean exit: the autosaves of ``keep`` (ids of unsaved work) stay, marked as kept, for the next
        launch to offer; the others are dropped (``discard``) or just released."""
        for project_id, about in list(self._locked.items()):
            if project_id in keep and self.path(project_id).is_file():
                with contextlib.suppress(ProjectError):
                    self._write_lock(project_id, {"host": self._lock_info["host"], "kept": True, **about})
            elif discard:
                self.discard(project_id)
            else:
                with contextlib.suppress(FileNotFoundError):
                    self._lock_path(project_id).unlink()
        self._locked.clear()
