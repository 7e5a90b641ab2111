"""Joint-position arrays ``(T, J, 3)`` in ``.npy`` files -> SMPL22.

Joint names come from, in this order: the ``joint_names=`` argument; a ``joint_names.json`` list beside the
file (the holosoma climbing sequences); the SMPL22 or SMPL24 layout when ``J`` is 22 or 24. A named rig is
matched like a BVH rig (Mixamo/LAFAN1/CMU/anatomical names, see :data:`core.data.bvh.BVH_RIGS`) or given by
``joint_map=``.

The files carry no frame rate: pass ``source_fps=``. Known sources supply it: the holosoma climbing mocap
is 120 fps, Z-up, metres; files in a ``new_joints`` folder (HumanML3D) are 20 fps, Y-up, metres.
Otherwise the up axis and the units are found from the body (``up='auto'``, ``units='auto'``).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from core.data.clip import MotionClip
from core.data.format_error import MotionFormatError
from core.data.labels import labels_for
from core.data.retarget import RetargetError, match_rig, output_times, retarget_positions
from core.data.rotations import resample_linear
from core.io.bounded import read_npy_file
from core.io.plain_json import json_safe
from core.limits import (
    MOTION_FILE_BYTES,
    MOTION_FRAMES,
    MOTION_JOINT_FRAMES,
    MOTION_JOINTS,
    MOTION_SECONDS,
    check_declared,
    check_file_size,
    check_resampled,
    check_values,
)
from core.regular_files import read_json
from core.skeleton import SMPL22, SMPL24

# holosoma-retargeting's mocap: a Mixamo-like body (Hips, Spine, Spine1, Neck, Head; no Spine2, so spine3
# is interpolated between Spine1 and Neck) plus fingers and "FootMod" copies of the ankles.
HOLOSOMA_MAP = {
    "pelvis": "Hips", "spine1": "Spine", "spine2": "Spine1", "neck": "Neck", "head": "Head",
    "left_hip": "LeftUpLeg", "left_knee": "LeftLeg", "left_ankle": "LeftFoot", "left_foot": "LeftToeBase",
    "right_hip": "RightUpLeg", "right_knee": "RightLeg", "right_ankle": "RightFoot", "right_foot": "RightToeBase",
    "left_collar": "LeftShoulder", "left_shoulder": "LeftArm", "left_elbow": "LeftForeArm", "left_wrist": "LeftHand",
    "right_collar": "RightShoulder", "right_shoulder": "RightArm", "right_elbow": "RightForeArm",
    "right_wrist": "RightHand",
}
HOLOSOMA_FPS = 120.0
HUMANML3D_FPS = 20.0


def _read_names_json(path: Path) -> list[str]:
    names = read_json(path, "the joint name list", lambda m: MotionFormatError(m, path))
    if isinstance(names, dict):  # {"joint_names": [...]} or {"0": "Hips", ...}
        names = names.get("joint_names", names.get("names", list(names.values())))
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise MotionFormatError("joint name list must be a JSON list of strings", path)
    return names


def read_positions(path: Path) -> np.ndarray:
    """A ``(T, J, 3)`` numeric array from a ``.npy`` file, its header checked against the limits before its
    data is read (never unpickled)."""
    def fail(m):
        return MotionFormatError(m, path)

    def check(h):
        if len(h.shape) != 3 or h.shape[2] != 3:
            raise fail(f"expected joint positions (frames, joints, 3), got shape {h.shape}")
        check_declared(h.shape[0], MOTION_FRAMES, "the frame count", fail, "frames")
        check_declared(h.shape[1], MOTION_JOINTS, "the joint count", fail, "joints")
        check_declared(h.shape[0] * h.shape[1], MOTION_JOINT_FRAMES,
                       f"frames x joints ({h.shape[0]:,} x {h.shape[1]})", fail)
    check_file_size(path, MOTION_FILE_BYTES, "the file", fail)
    return read_npy_file(path, "the array", fail, kinds="iuf", check=check)


def load_positions_npy(path: str | Path, fps: float = 30, joint_names=None, source_fps: float | None = None,
                       joint_map: dict[str, str] | None = None, up: str | None = None,
                       units: str | float | None = None, name: str | None = None) -> MotionClip:
    """A ``(T, J, 3)`` joint-position ``.npy`` as a :class:`MotionClip` on SMPL22 at ``fps``."""
    path = Path(path)
    arr = read_positions(path)
    if arr.shape[0] == 0:
        raise MotionFormatError("the motion has zero frames", path)
    check_values(arr, "the motion", lambda m: MotionFormatError(m, path))
    n_j = arr.shape[1]
    kind = "generic"
    names_json = path.parent / "joint_names.json"
    if joint_names is None and names_json.is_file():
        joint_names = _read_names_json(names_json)
        if len(joint_names) != n_j:
            raise MotionFormatError(f"{names_json.name} lists {len(joint_names)} joints but the array has {n_j}", path)
        if "LeftFootMod" in joint_names:
            kind = "holosoma"
    if joint_names is None:
        if n_j == 22:
            joint_names = list(SMPL22.joint_names)
        elif n_j == 24:
            joint_names = list(SMPL24.joint_names)
        else:
            raise MotionFormatError(f"{n_j} joints and no joint names: pass joint_names= (or put a "
                                    "joint_names.json beside the file); 22 or 24 joints are read as SMPL", path)
    joint_names = [str(n) for n in joint_names]
    if len(joint_names) != n_j:
        raise MotionFormatError(f"{len(joint_names)} joint names for {n_j} joints", path)
    if kind == "generic" and path.parent.name == "new_joints" and n_j == 22:
        kind = "humanml3d"
    if source_fps is None:
        source_fps = {"holosoma": HOLOSOMA_FPS, "humanml3d": HUMANML3D_FPS}.get(kind)
        if source_fps is None:
            raise MotionFormatError("a joint-position .npy has no frame rate: pass source_fps=", path)
    def fail(m):
        return MotionFormatError(m, path)
    if isinstance(source_fps, bool) or not isinstance(source_fps, (int, float)) or \
            not (math.isfinite(source_fps) and source_fps > 0):
        raise fail(f"source_fps must be a positive number, not {source_fps!r}")
    duration = (arr.shape[0] - 1) / float(source_fps)
    check_declared(duration, MOTION_SECONDS, f"the motion's duration at {source_fps:g} fps", fail, "s")
    check_resampled(duration, fps, len(SMPL22.joint_names), fail)
    if up is None:
        up = {"holosoma": "z", "humanml3d": "y"}.get(kind, "auto")
    if units is None:
        units = "m" if kind in ("holosoma", "humanml3d") else "auto"
    try:
        if joint_map is not None:
            rig = "custom"
        elif kind == "holosoma":
            rig, joint_map = "holosoma", HOLOSOMA_MAP
        elif set(SMPL22.joint_names) <= set(joint_names):
            rig, joint_map = "smpl", {n: n for n in SMPL22.joint_names}
        else:
            from core.data.bvh import BVH_RIGS
            rig, joint_map = match_rig(joint_names, BVH_RIGS)
        smpl, info = retarget_positions(arr, joint_names, joint_map, up=up, units=units)
    except RetargetError as e:
        raise MotionFormatError(str(e), path) from None
    times = np.arange(arr.shape[0]) / float(source_fps)
    t_out = output_times(float(times[-1]), fps)
    smpl = resample_linear(times, smpl, t_out)
    clip_name = name or path.stem
    meta = {"format": f"positions_npy:{kind}", "rig": rig, "source_fps": float(source_fps),
            "source_frames": int(arr.shape[0]), "source_joints": int(n_j),
            "source_duration_s": float(times[-1]), **info}
    return MotionClip(positions=smpl, fps=float(fps), name=clip_name, source=str(path),
                      texts=labels_for(clip_name), meta=json_safe(meta))
