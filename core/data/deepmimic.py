"""DeepMimic reference motions (pybullet's ``humanoid3d_*.txt`` and ``walker/*.txt``) -> SMPL22.

A clip is JSON: ``{"Loop": ..., "Frames": [[dt, root_pos(3), root_quat(4), chest q, neck q, r_hip q,
r_knee, r_ankle q, r_shoulder q, r_elbow, l_hip q, l_knee, l_ankle q, l_shoulder q, l_elbow], ...]}``
(44 numbers a frame, quaternions w, x, y, z; knees and elbows are angles about the local z axis).
``dt`` is the time from a frame to the next one, so frame ``i`` starts at ``sum(dt[:i])``; the last
frame's ``dt`` is often 0. The character is Y-up, metres, facing +X with its right side towards +Z.

Forward kinematics uses the joint offsets of ``humanoid.urdf`` times 0.25 (the urdf is in its own units;
0.25 gives thighs of 0.42 m and a standing pelvis of about 0.85 m, matching the clips' root heights).
Every joint frame is aligned with the parent's at rest (all urdf ``rpy`` are 0), so
``G_j = G_parent R_j`` and ``p_j = p_parent + G_parent offset_j``. Rotations are resampled (slerp) to
the requested fps before FK, so bones keep their lengths.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from core.data.clip import MotionClip
from core.data.format_error import MotionFormatError
from core.data.labels import labels_for
from core.data.retarget import RetargetError, output_times, retarget_positions
from core.data.rotations import axis_rotation, quat_to_matrix, resample_linear, resample_quats
from core.io.plain_json import json_safe
from core.limits import (
    MOTION_FRAMES,
    MOTION_JSON_BYTES,
    MOTION_SECONDS,
    check_declared,
    check_file_size,
    check_resampled,
    check_values,
)

URDF_SCALE = 0.25
FRAME_SIZE = 44

# name, parent, urdf offset (urdf units), kind ('root', 'sphere' = quaternion, 'revolute' = angle about z,
# 'site' = fixed point), column of its first value in a frame (None for fixed points)
_JOINTS = (
    ("root", None, (0.0, 0.0, 0.0), "root", 4),
    ("chest", "root", (0.0, 0.944604, 0.0), "sphere", 8),
    ("neck", "chest", (0.0, 0.895576, 0.0), "sphere", 12),
    ("right_hip", "root", (0.0, 0.0, 0.339548), "sphere", 16),
    ("right_knee", "right_hip", (0.0, -1.686184, 0.0), "revolute", 20),
    ("right_ankle", "right_knee", (0.0, -1.639480, 0.0), "sphere", 21),
    ("right_shoulder", "chest", (-0.096200, 0.974000, 0.732440), "sphere", 25),
    ("right_elbow", "right_shoulder", (0.0, -1.099152, 0.0), "revolute", 29),
    ("left_hip", "root", (0.0, 0.0, -0.339548), "sphere", 30),
    ("left_knee", "left_hip", (0.0, -1.686184, 0.0), "revolute", 34),
    ("left_ankle", "left_knee", (0.0, -1.639480, 0.0), "sphere", 35),
    ("left_shoulder", "chest", (-0.096200, 0.974000, -0.732440), "sphere", 39),
    ("left_elbow", "left_shoulder", (0.0, -1.099152, 0.0), "revolute", 43),
    # fixed points, urdf units in the parent's frame
    ("right_wrist", "right_elbow", (0.0, -1.035788, 0.0), "site", None),
    ("left_wrist", "left_elbow", (0.0, -1.035788, 0.0), "site", None),
    # head: 0.1 m up the neck link (its sphere is centred 0.175 m up); toes: the front-bottom of the foot
    # box (centre (0.18, -0.09, 0), size 0.708 x 0.22 x 0.36), i.e. the ball of the foot on the sole
    ("head", "neck", (0.0, 0.4, 0.0), "site", None),
    ("right_toe", "right_ankle", (0.44, -0.2, 0.0), "site", None),
    ("left_toe", "left_ankle", (0.44, -0.2, 0.0), "site", None),
)
JOINT_NAMES = tuple(j[0] for j in _JOINTS)

# SMPL22 joint -> DeepMimic joint (spine1/2/3 are interpolated along root-chest-neck, collars filled)
DEEPMIMIC_MAP = {
    "pelvis": "root", "spine2": "chest", "neck": "neck", "head": "head",
    "left_hip": "left_hip", "left_knee": "left_knee", "left_ankle": "left_ankle", "left_foot": "left_toe",
    "right_hip": "right_hip", "right_knee": "right_knee", "right_ankle": "right_ankle", "right_foot": "right_toe",
    "left_shoulder": "left_shoulder", "left_elbow": "left_elbow", "left_wrist": "left_wrist",
    "right_shoulder": "right_shoulder", "right_elbow": "right_elbow", "right_wrist": "right_wrist",
}


def read_deepmimic(path: str | Path) -> tuple[np.ndarray, dict]:
    """The frames ``(T, 44)`` float64 and the other top-level keys of a DeepMimic clip."""
    path = Path(path)
    check_file_size(path, MOTION_JSON_BYTES, "the clip", lambda m: MotionFormatError(m, path))
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as e:
        raise MotionFormatError(f"not valid JSON ({e.msg}, column {e.colno})", path, e.lineno) from None
    except UnicodeDecodeError:
        raise MotionFormatError("not a text file", path) from None
    except RecursionError:
        raise MotionFormatError("not a DeepMimic clip: its JSON is nested too deeply", path) from None
    except ValueError as e:     # e.g. a number with more digits than Python converts
        raise MotionFormatError(f"not valid JSON ({str(e)[:120]})", path) from None
    except OSError as e:
        raise MotionFormatError(f"cannot read the file ({e.strerror or e})", path) from None
    if not isinstance(doc, dict) or "Frames" not in doc:
        raise MotionFormatError("a DeepMimic clip is a JSON object with a \"Frames\" list", path)
    frames = doc["Frames"]
    if not isinstance(frames, list):
        raise MotionFormatError(f"\"Frames\" must be a list of frames, not {type(frames).__name__}", path)
    if not frames:
        raise MotionFormatError("\"Frames\" is empty: the clip has no frames", path)
    check_declared(len(frames), MOTION_FRAMES, "the number of frames", lambda m: MotionFormatError(m, path),
                   "frames")
    for i, fr in enumerate(frames):
        if not isinstance(fr, list) or len(fr) != FRAME_SIZE:
            n = len(fr) if isinstance(fr, list) else type(fr).__name__
            raise MotionFormatError(f"frame {i} has {n} values; a DeepMimic humanoid frame has {FRAME_SIZE} "
                                    "(dt, root position 3, root quaternion 4, and 8 quaternion / 4 angle joints)", path)
        bad = [k for k, v in enumerate(fr) if isinstance(v, bool) or not isinstance(v, (int, float))]
        if bad:
            raise MotionFormatError(f"frame {i}, value {bad[0]} is {repr(fr[bad[0]])[:60]}, not a number", path)
    try:
        arr = np.asarray(frames, dtype=np.float64)
    except OverflowError:
        raise MotionFormatError("a frame holds an integer too large for a number", path) from None
    if not np.isfinite(arr).all():
        i = int(np.argwhere(~np.isfinite(arr))[0, 0])
        raise MotionFormatError(f"frame {i} contains NaN or infinite values", path)
    check_values(arr, "the clip", lambda m: MotionFormatError(m, path))
    if (arr[:, 0] < 0).any():
        i = int(np.argmax(arr[:, 0] < 0))
        raise MotionFormatError(f"frame {i} has a negative duration dt = {arr[i, 0]}", path)
    check_declared(float(arr[:-1, 0].sum()), MOTION_SECONDS, "the clip's duration (the sum of its dt)",
                   lambda m: MotionFormatError(m, path), "s")
    return arr, {k: v for k, v in doc.items() if k != "Frames"}


def frame_times(frames: np.ndarray) -> np.ndarray:
    """Start time of each frame: the cumulative sum of the previous frames' dt."""
    return np.concatenate([[0.0], np.cumsum(frames[:-1, 0])])


def forward_kinematics(frames: np.ndarray) -> np.ndarray:
    """``(T, 44)`` frames -> world positions ``(T, len(JOINT_NAMES), 3)`` in the clip's own frame (metres)."""
    t = frames.shape[0]
    pos = np.zeros((t, len(_JOINTS), 3))
    rot = np.zeros((t, len(_JOINTS), 3, 3))
    index = {n: i for i, n in enumerate(JOINT_NAMES)}
    for j, (_name, parent, off, kind, col) in enumerate(_JOINTS):
        if kind == "root":
            pos[:, j] = frames[:, 1:4]
            rot[:, j] = quat_to_matrix(frames[:, col:col + 4])
            continue
        p = index[parent]
        pos[:, j] = pos[:, p] + np.einsum("tij,j->ti", rot[:, p], np.asarray(off) * URDF_SCALE)
        if kind == "sphere":
            local = quat_to_matrix(frames[:, col:col + 4])
        elif kind == "revolute":
            local = axis_rotation("z", frames[:, col])
        else:
            local = np.broadcast_to(np.eye(3), (t, 3, 3))
        rot[:, j] = rot[:, p] @ local
    return pos


def resample_frames(frames: np.ndarray, t_out: np.ndarray) -> np.ndarray:
    """Frames at the times ``t_out``: slerp for quaternions, linear for root position and hinge angles."""
    times = frame_times(frames)
    out = np.zeros((len(t_out), FRAME_SIZE))
    out[:, 1:4] = resample_linear(times, frames[:, 1:4], t_out)
    for *_, kind, col in _JOINTS:
        if kind in ("root", "sphere"):
            out[:, col:col + 4] = resample_quats(times, frames[:, col:col + 4], t_out)
        elif kind == "revolute":
            out[:, col] = resample_linear(times, frames[:, col], t_out)
    out[:-1, 0] = np.diff(t_out)
    return out


def load_deepmimic(path: str | Path, fps: float = 30, name: str | None = None) -> MotionClip:
    """A DeepMimic clip as a :class:`MotionClip` on SMPL22 at ``fps``."""
    path = Path(path)
    frames, extra = read_deepmimic(path)
    times = frame_times(frames)
    duration = float(times[-1])
    check_resampled(duration, fps, len(JOINT_NAMES), lambda m: MotionFormatError(m, path))
    t_out = output_times(duration, fps)
    pos = forward_kinematics(resample_frames(frames, t_out))
    try:
        smpl, info = retarget_positions(pos, JOINT_NAMES, DEEPMIMIC_MAP, up="y", units="m")
    except RetargetError as e:
        raise MotionFormatError(str(e), path) from None
    dts = frames[:-1, 0] if len(frames) > 1 else frames[:, 0]
    src_fps = float(1.0 / np.median(dts[dts > 0])) if (dts > 0).any() else None
    clip_name = name or path.stem
    meta = {
        "format": "deepmimic", "source_fps": src_fps, "source_frames": int(frames.shape[0]),
        "source_joints": 15, "source_duration_s": duration, "units": "m", "loop": extra.get("Loop"),
        "urdf_scale": URDF_SCALE, **info,
    }
    return MotionClip(positions=smpl, fps=float(fps), name=clip_name, source=str(path),
                      texts=labels_for(clip_name), meta=json_safe(meta))
