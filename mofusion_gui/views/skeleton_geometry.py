"""The skeleton's geometry for the 3D view: checked poses, bone line cells, side colours, the rest pose and
the shadow on the floor (plain numpy; the view writes them into its meshes)."""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from . import colors


def as_pose(pose, n_joints: int, what: str = "pose") -> np.ndarray:
    p = np.asarray(pose, dtype=np.float64)
    if p.shape != (n_joints, 3):
        raise ValueError(f"{what} must have shape ({n_joints}, 3) for this skeleton, got {p.shape}")
    if not np.isfinite(p).all():
        raise ValueError(f"{what} contains NaN or infinite coordinates")
    return p


def line_cells(bones: Sequence[tuple[int, int]]) -> np.ndarray:
    return np.array([(2, a, b) for a, b in bones], dtype=np.int64).ravel()


def bone_side_rgb(joint_names: Sequence[str] | None, bones) -> np.ndarray:
    """One colour per bone: left side, right side or midline, from the child joint's name."""
    out = np.empty((len(bones), 3), dtype=np.uint8)
    left, right, centre = (colors.rgb255(c) for c in (colors.BONE_LEFT, colors.BONE_RIGHT, colors.BONE_CENTER))
    for i, (_, child) in enumerate(bones):
        name = joint_names[child] if joint_names is not None else ""
        out[i] = left if name.startswith("left_") else right if name.startswith("right_") else centre
    return out


def rest_pose(skeleton, parents) -> np.ndarray:
    offsets = getattr(skeleton, "rest_offsets", None)
    n = len(parents)
    pose = np.zeros((n, 3))
    if offsets is None:
        return pose
    offsets = np.asarray(offsets, dtype=np.float64)
    if offsets.shape != (n, 3):
        return pose
    for j, p in enumerate(parents):
        if p >= 0:
            pose[j] = pose[p] + offsets[j]
    pose[:, 1] -= pose[:, 1].min()  # stand on the floor
    return pose

def shadow_points(pose: np.ndarray) -> np.ndarray:
    s = np.array(pose, dtype=np.float64, copy=True)
    s[:, 1] = 0.004  # just above the floor, below nothing
    return s
