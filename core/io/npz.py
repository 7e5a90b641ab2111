"""Motion ``.npz`` files: joint positions + fps + skeleton + free-form metadata, never pickled.

Layout (every entry a plain numeric or string array, so ``np.load(..., allow_pickle=False)`` reads it)::

    positions   (N, J, 3) float32 world joint positions, metres, Y up, facing +Z
    fps         () float64
    skeleton    () str: JSON of Skeleton.to_dict()
    meta        () str: JSON object of the keyword metadata
    <extra>     optional numeric arrays, e.g. SMPL-style ``poses`` (N, 72), ``trans`` (N, 3), ``betas`` (10,)

Extra arrays are given as ``arrays={"poses": ..., "trans": ...}`` and come back in ``meta["arrays"]``.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from core.io.atomic import atomic_write
from core.io.bounded import BoundedZip
from core.limits import MOTION_FRAMES, MOTION_JOINTS, MOTION_SECONDS, SMALL_FILE_BYTES, check_declared
from core.regular_files import open_regular, parse_json
from core.skeleton import Skeleton

_RESERVED = ("positions", "fps", "skeleton", "meta")


class MotionFileError(ValueError):
    """A motion .npz that cannot be written or read; the message names the problem."""


def _check_positions(positions, skeleton: Skeleton) -> np.ndarray:
    p = np.asarray(positions)
    if p.ndim != 3 or p.shape[2] != 3:
        raise MotionFileError(f"positions must have shape (frames, joints, 3), not {p.shape}")
    if p.shape[1] != skeleton.n_joints:
        raise MotionFileError(f"positions have {p.shape[1]} joints but skeleton {skeleton.name!r} has "
                              f"{skeleton.n_joints}")
    if not np.issubdtype(p.dtype, np.number):
        raise MotionFileError(f"positions must be numbers, not {p.dtype}")
    if not np.all(np.isfinite(p)):
        raise MotionFileError("positions contain NaN or infinite values")
    return p.astype(np.float32, copy=False)


def save_motion_npz(path: str | os.PathLike, positions, fps: float, skeleton: Skeleton,
                    arrays: dict | None = None, **meta) -> Path:
    """Write a motion file atomically. ``meta`` must be JSON-serialisable; returns the path."""
    p = _check_positions(positions, skeleton)
    if not (isinstance(fps, (int, float, np.number)) and float(fps) > 0):
        raise MotionFileError(f"fps must be a positive number, not {fps!r}")
    try:
        meta_json = json.dumps(meta, allow_nan=False)
    except (TypeError, ValueError) as e:
        raise MotionFileError(f"metadata cannot be stored as JSON: {e}") from None
    payload = {"positions": p, "fps": np.float64(fps),
               "skeleton": np.str_(json.dumps(skeleton.to_dict())), "meta": np.str_(meta_json)}
    for name, value in (arrays or {}).items():
        if name in _RESERVED:
            raise MotionFileError(f"extra array name {name!r} is reserved; choose another")
        a = np.asarray(value)
        if a.dtype == object:
            raise MotionFileError(f"extra array {name!r} holds Python objects; only numeric arrays are stored")
        payload[name] = a
    path = Path(path)
    with atomic_write(path, "wb") as f:
        np.savez_compressed(f, **payload)
    return path


def load_motion_npz(path: str | os.PathLike):
    """Read ``(positions (N,J,3) float32, fps, skeleton, meta dict)``; extra arrays in ``meta["arrays"]``.

    Every member's declared size and ``.npy`` header are checked against :mod:`core.limits` before it is
    read (:class:`core.io.bounded.BoundedZip`); nothing is unpickled. Raises :class:`MotionFileError`
    naming the file and the problem, whatever the bytes.
    """
    path = Path(path)
    with open_regular(path, f"motion file {path}", MotionFileError) as f:
        if f.read(6) == b"\x93NUMPY":
            raise MotionFileError(f"{path} holds a single array, not a motion .npz (positions, fps, skeleton)")

    def fail(message: str) -> MotionFileError:
        return MotionFileError(f"{path}: {message}")

    try:
        z = BoundedZip(path, "the archive", MotionFileError)
    except MotionFileError as e:
        raise MotionFileError(f"{path} is not a readable motion .npz file: {e}") from None
    z.fail = fail
    with z:
        names = {n[:-4] for n in z.names() if n.endswith(".npy")}
        for required in ("positions", "fps", "skeleton"):
            if required not in names:
                raise MotionFileError(f"{path} lacks the array {required!r}")
        text_bytes = 4 * SMALL_FILE_BYTES               # '<U' arrays store 4 bytes a character
        heads = {"positions": z.npy_header("positions.npy", "the array 'positions'"),
                 "fps": z.npy_header("fps.npy", "the array 'fps'"),
                 "skeleton": z.npy_header("skeleton.npy", "the array 'skeleton'", kinds="U", max_bytes=text_bytes)}
        if "meta" in names:
            heads["meta"] = z.npy_header("meta.npy", "the array 'meta'", kinds="U", max_bytes=text_bytes)
        for n in sorted(names - set(_RESERVED)):
            heads[n] = z.npy_header(f"{n}.npy", f"the extra array {n!r}")
        shape = heads["positions"].shape
        if len(shape) != 3 or shape[2] != 3:
            raise MotionFileError(f"{path}: positions must have shape (frames, joints, 3), not {shape}")
        check_declared(shape[0], MOTION_FRAMES, "the frame count of 'positions'", fail, "frames")
        check_declared(shape[1], MOTION_JOINTS, "the joint count of 'positions'", fail, "joints")
        for n in ("fps", "skeleton", "meta"):
            if n in heads and heads[n].shape != ():
                raise MotionFileError(f"{path}: {n!r} must be a single value, not an array of shape {heads[n].shape}")
        verify = z.needs_verification([f"{n}.npy" for n in heads])
        data = {n: z.read_npy(f"{n}.npy", f"the array {n!r}", h, verify=verify or None) for n, h in heads.items()}
    positions = data["positions"]
    fps = float(data["fps"])
    skel_json = str(data["skeleton"])
    meta_json = str(data["meta"]) if "meta" in data else "{}"
    extras = {n: data[n] for n in sorted(set(data) - set(_RESERVED))}
    try:
        skeleton = Skeleton.from_dict(json.loads(skel_json))
    except (json.JSONDecodeError, ValueError, TypeError, AttributeError, KeyError, RecursionError) as e:
        raise MotionFileError(f"{path}: the skeleton entry is not a valid skeleton description ({e})") from None
    meta = parse_json(meta_json, "the metadata", fail)
    if not isinstance(meta, dict):
        raise MotionFileError(f"{path}: the metadata must be a JSON object")
    if not fps > 0 or not np.isfinite(fps):
        raise MotionFileError(f"{path}: fps must be a positive number, not {fps}")
    # a motion's duration bounds what resampling it to another rate allocates
    check_declared((shape[0] - 1) / fps, MOTION_SECONDS, f"the motion's duration at {fps:g} fps", fail, "s")
    try:
        positions = _check_positions(positions, skeleton)
    except MotionFileError as e:
        raise MotionFileError(f"{path}: {e}") from None
    if extras:
        meta["arrays"] = extras
    return positions, fps, skeleton, meta
