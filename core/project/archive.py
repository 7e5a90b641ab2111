"""The ``.mofusion`` format: ``project.json`` and ``arrays.npz`` in one zip, written atomically and read
with every declared size checked first (see :mod:`core.project`)."""
from __future__ import annotations

import contextlib
import io
import json
import os
import time
import zipfile
from pathlib import Path

import numpy as np

from core.editing.pins import Pin  # the editor's one Pin type is what the file stores
from core.io.atomic import WriteError, atomic_write
from core.io.bounded import BoundedZip, NpyHeader
from core.io.plain_json import json_safe
from core.limits import (
    PROJECT_CANDIDATES,
    PROJECT_FRAMES,
    PROJECT_HISTORY,
    PROJECT_PINS,
    SMALL_FILE_BYTES,
    TEXT_CHARS,
    ZIP_TOTAL_BYTES,
    check_declared,
    check_regular_file,
)
from core.project.data import (
    FORMAT_NAME,
    SCHEMA_VERSION,
    AudioRef,
    HistoryEntry,
    ModelRef,
    Project,
    ProjectError,
    _check_pin,
    _check_rig_offsets,
    _is_int,
    _new_id,
    _validate,
)
from core.regular_files import parse_json
from core.skeleton import Skeleton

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
    if project.tempo is not None:
        doc["tempo"] = dict(project.tempo)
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
    tempo = _get(doc, "tempo", dict, "the song's tempo correction", optional=True)    # absent before it existed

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
                      missing_audio=missing, rig_offsets=None if rig_t is None else data[rig_t], tempo=tempo)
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
