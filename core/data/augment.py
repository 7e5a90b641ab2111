"""Data augmentation on world joint positions ``(N, J, 3)``; every random choice comes from a numpy Generator.

- mirroring swaps the body's left and right (x -> -x plus the joint swap), which doubles the data and keeps
  the symmetry loss honest (a left bone becomes the right one);
- random crops pick training windows;
- rotations about the vertical axis change the facing direction (the features keep world-space root
  positions, so the model otherwise only sees each clip's own heading);
- ``tile_loop`` repeats a cyclic clip (DeepMimic's ``"Loop": "wrap"``), carrying each cycle's heading turn and
  displacement over into the next so the root keeps travelling.
"""
from __future__ import annotations

import numpy as np

from core.skeleton import SMPL22, Skeleton


class AugmentError(ValueError):
    """An augmentation that cannot be applied to the given motion."""


def _positions(positions) -> np.ndarray:
    p = np.asarray(positions)
    if p.ndim != 3 or p.shape[2] != 3:
        raise AugmentError(f"motion positions must be (frames, joints, 3), got shape {p.shape}")
    return p


def mirror(positions, skeleton: Skeleton = SMPL22) -> np.ndarray:
    """Left/right mirror image of a motion (through the YZ plane, joints swapped)."""
    p = _positions(positions)
    if p.shape[1] != skeleton.n_joints:
        raise AugmentError(f"motion has {p.shape[1]} joints but skeleton {skeleton.name!r} has {skeleton.n_joints}")
    return skeleton.mirror_positions(p)


def random_mirror(positions, rng: np.random.Generator, p: float = 0.5,
                  skeleton: Skeleton = SMPL22) -> tuple[np.ndarray, bool]:
    """Mirror with probability ``p``; returns the motion and whether it was mirrored."""
    if rng.random() < p:
        return mirror(positions, skeleton), True
    return np.asarray(positions), False


def random_crop_start(n_frames: int, window: int, rng: np.random.Generator) -> int:
    """A uniformly random start so that ``[start, start + window)`` fits in ``n_frames``."""
    if window < 1:
        raise AugmentError(f"crop window must be at least 1 frame, got {window}")
    if n_frames < window:
        raise AugmentError(f"a {window}-frame crop does not fit in a {n_frames}-frame motion")
    return int(rng.integers(0, n_frames - window + 1))


def random_crop(positions, window: int, rng: np.random.Generator) -> tuple[np.ndarray, int]:
    """A random ``window``-frame crop and its start frame."""
    p = _positions(positions)
    start = random_crop_start(p.shape[0], window, rng)
    return p[start:start + window], start


def rotation_y(angle: float) -> np.ndarray:
    """3x3 rotation by ``angle`` radians about +Y (right-handed: +Z turns towards +X)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rotate_y(positions, angle: float, pivot=None) -> np.ndarray:
    """Rotate a whole motion about the vertical axis through ``pivot`` (default: frame 0's root, on the floor)."""
    p = _positions(positions)
    if pivot is None:
        pivot = np.array([p[0, 0, 0], 0.0, p[0, 0, 2]])
    pivot = np.asarray(pivot, dtype=np.float64)
    out = (p.astype(np.float64) - pivot) @ rotation_y(angle).T + pivot
    return out.astype(p.dtype)


def random_rotate_y(positions, rng: np.random.Generator, max_angle: float = np.pi) -> tuple[np.ndarray, float]:
    """Rotate by an angle drawn uniformly from ``[-max_angle, max_angle]``; returns the motion and the angle."""
    angle = float(rng.uniform(-max_angle, max_angle))
    return rotate_y(positions, angle), angle


def heading(positions, skeleton: Skeleton = SMPL22) -> np.ndarray:
    """Facing angle about +Y per frame (0 = facing +Z), from the hip line (left hip minus right hip)."""
    p = _positions(positions)
    across = p[:, skeleton.index("left_hip")] - p[:, skeleton.index("right_hip")]
    # Facing is the hip line turned by -90 degrees about Y: left +X means facing +Z.
    return np.arctan2(-across[:, 2], across[:, 0])


def is_cyclic(positions, skeleton: Skeleton = SMPL22, tolerance: float = 0.05) -> bool:
    """Whether the last pose repeats the first up to a heading turn and a translation (mean joint error, m)."""
    p = _positions(positions).astype(np.float64)
    if p.shape[0] < 3:
        return False
    a, b = p[0] - p[0, :1], p[-1] - p[-1, :1]
    turn = heading(p[-1:], skeleton)[0] - heading(p[:1], skeleton)[0]
    a = a @ rotation_y(turn).T
    return float(np.linalg.norm(a - b, axis=-1).mean()) < tolerance


def tile_loop(positions, n_frames: int, skeleton: Skeleton = SMPL22, blend_frames: int = 8) -> np.ndarray:
    """Repeat a cyclic motion until it has ``n_frames`` frames.

    The last frame of a DeepMimic "wrap" clip repeats its first pose, so each new cycle drops its first frame
    and is turned and moved so that it starts where the previous cycle ended (heading about Y, floor XZ).
    What remains of the pose mismatch between a cycle's last and first frame is faded out over the next
    cycle's first ``blend_frames`` frames, so the seam does not jump; the blended poses get the clip's bone
    lengths back (each bone keeps its blended direction), so the skeleton stays rigid.
    """
    p = _positions(positions).astype(np.float64)
    if p.shape[0] < 3:
        raise AugmentError(f"a looping clip needs at least 3 frames, got {p.shape[0]}")
    if n_frames <= p.shape[0]:
        return p[:n_frames].astype(np.float32)
    turn = heading(p[-1:], skeleton)[0] - heading(p[:1], skeleton)[0]
    rot = rotation_y(turn)
    first_root = p[0, 0]
    blend = int(min(max(blend_frames, 0), (p.shape[0] - 1) // 3))
    fade = (1.0 - np.arange(1, blend + 1) / (blend + 1))[:, None, None]
    lengths = skeleton.bone_lengths(p).mean(axis=0) if p.shape[1] == skeleton.n_joints else None
    pieces = [p]
    total = p.shape[0]
    prev_last = p[-1]
    cum_rot = np.eye(3)
    while total < n_frames:
        cum_rot = rot @ cum_rot
        # Place the new cycle so its (dropped) first frame's root sits on the previous cycle's last root.
        anchor = np.array([prev_last[0, 0], first_root[1], prev_last[0, 2]])
        cycle = (p - first_root) @ cum_rot.T + anchor
        piece = cycle[1:].copy()
        if blend:
            piece[:blend] = _with_bone_lengths(piece[:blend] + (prev_last - cycle[0])[None] * fade,
                                               skeleton, lengths)
        pieces.append(piece)
        total += piece.shape[0]
        prev_last = piece[-1]
    return np.concatenate(pieces, axis=0)[:n_frames].astype(np.float32)


def _with_bone_lengths(frames: np.ndarray, skeleton: Skeleton, lengths) -> np.ndarray:
    """Rebuild ``(F, J, 3)`` poses from the root outwards with the given bone lengths, keeping bone directions."""
    if lengths is None:
        return frames
    out = frames.copy()
    for k, (parent, child) in enumerate(skeleton.bones):
        d = frames[:, child] - frames[:, parent]
        norm = np.linalg.norm(d, axis=-1, keepdims=True)
        out[:, child] = out[:, parent] + d / np.maximum(norm, 1e-9) * lengths[k]
    return out


# Body parts whose bones scale together under :func:`scale_body`, by each bone's child joint (SMPL22 names);
# a part scales both sides alike, so a body stays symmetric. The pelvis-to-hip bones belong to the legs, so
# that a foot on the floor stays on it.
BODY_PARTS = {
    "legs": ("left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle", "left_foot",
             "right_foot"),
    "trunk": ("spine1", "spine2", "spine3", "neck", "head", "left_collar", "right_collar"),
    "arms": ("left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist"),
}


def scale_body(positions, height: float = 1.0, parts: dict[str, float] | None = None,
               skeleton: Skeleton = SMPL22) -> np.ndarray:
    """The motion of a body ``height`` times as tall, each of :data:`BODY_PARTS` a further ``parts[name]`` times
    as long: every bone keeps its direction in every frame, its length scaled by its part's factor; the root's
    path (height and floor travel, about frame 0's root on the floor) scales with the legs, since a longer leg
    takes a longer stride. Feet on the floor (y = 0) stay there."""
    p = _positions(positions).astype(np.float64)
    if p.shape[1] != skeleton.n_joints:
        raise AugmentError(f"motion has {p.shape[1]} joints but skeleton {skeleton.name!r} has {skeleton.n_joints}")
    parts = dict(parts or {})
    unknown = sorted(set(parts) - set(BODY_PARTS))
    if unknown:
        raise AugmentError(f"unknown body part(s) {', '.join(unknown)}; known: {', '.join(BODY_PARTS)}")
    factors = {k: float(height) * float(parts.get(k, 1.0)) for k in BODY_PARTS}
    if not all(np.isfinite(f) and 0.5 <= f <= 2.0 for f in factors.values()):
        raise AugmentError(f"body scale factors must lie within 0.5-2, got height {height} and parts {parts}")
    per_joint = np.ones(skeleton.n_joints)
    for part, joints in BODY_PARTS.items():
        for name in joints:
            per_joint[skeleton.index(name)] = factors[part]
    out = np.empty_like(p)
    pivot = np.array([p[0, 0, 0], 0.0, p[0, 0, 2]])
    out[:, 0] = (p[:, 0] - pivot) * factors["legs"] + pivot
    for j, parent in enumerate(skeleton.parents):
        if parent < 0:
            continue
        if parent >= j:
            raise AugmentError(f"skeleton {skeleton.name!r} lists joint {j} before its parent {parent}")
        out[:, j] = out[:, parent] + (p[:, j] - p[:, parent]) * per_joint[j]
    return out.astype(np.float32)
