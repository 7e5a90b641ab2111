"""The rotation maths of aiming bones, shared by the BVH writer (:mod:`core.io.bvh_export`) and the rig fit
(:mod:`core.rig`): a joint's rotation is the one that takes its children's rest offsets to their posed
directions, the shortest arc for one child, Kabsch for several, and kept flip-free in time.

All functions are numpy and batched over leading axes; matrices act on column vectors (``v' = R @ v``).
"""
from __future__ import annotations

import numpy as np

from core.skeleton import Skeleton

_EPS = 1e-9


class RestOffsetsError(ValueError):
    """Rest offsets of the wrong shape for the skeleton; the message says which."""


def normalize(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, _EPS), n[..., 0]


def skew(v: np.ndarray) -> np.ndarray:
    z = np.zeros(v.shape[:-1])
    return np.stack([np.stack([z, -v[..., 2], v[..., 1]], -1),
                     np.stack([v[..., 2], z, -v[..., 0]], -1),
                     np.stack([-v[..., 1], v[..., 0], z], -1)], -2)


def shortest_arc(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation matrices taking unit vectors ``a`` to unit vectors ``b`` (not antiparallel)."""
    v = np.cross(a, b)
    c = np.sum(a * b, axis=-1)
    k = skew(v)
    return np.eye(3) + k + (k @ k) / (1.0 + c)[..., None, None]


def half_turn(a: np.ndarray) -> np.ndarray:
    """A 180-degree rotation about some axis perpendicular to the unit vector ``a``."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    axis, _ = normalize(np.cross(a, helper))
    return 2.0 * np.outer(axis, axis) - np.eye(3)


def kabsch(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Best-fit rotations R with R @ src_k ~ dst_k; src/dst ``(N, K, 3)``. Returns (R, degenerate mask)."""
    h = np.einsum("nki,nkj->nij", src, dst)
    u, s, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(np.swapaxes(vt, -1, -2) @ np.swapaxes(u, -1, -2)))
    d[d == 0] = 1.0
    fix = np.ones((len(h), 3))
    fix[:, 2] = d
    r = np.swapaxes(vt, -1, -2) @ (fix[:, :, None] * np.swapaxes(u, -1, -2))
    degenerate = s[:, 1] < 1e-6 * np.maximum(s[:, 0], _EPS)
    return r, degenerate


def children(skeleton: Skeleton) -> list[list[int]]:
    kids = [[] for _ in range(skeleton.n_joints)]
    for j, p in enumerate(skeleton.parents):
        if p >= 0:
            kids[p].append(j)
    return kids


def rest_offsets_for(positions: np.ndarray, skeleton: Skeleton, rest_offsets=None) -> np.ndarray:
    """Rest offsets ``(J, 3)`` in metres: rest directions scaled to the motion's mean bone lengths."""
    p = np.asarray(positions, dtype=np.float64)
    parents = np.array(skeleton.parents)
    src = rest_offsets if rest_offsets is not None else skeleton.rest_offsets
    first = p[0] - p[0, np.maximum(parents, 0)]
    if src is None:
        src = first
    src = np.asarray(src, dtype=np.float64)
    if src.shape != (skeleton.n_joints, 3):
        raise RestOffsetsError(f"rest offsets must have shape ({skeleton.n_joints}, 3), not {src.shape}")
    out = np.zeros((skeleton.n_joints, 3))
    for j in range(1, skeleton.n_joints):
        length = float(np.mean(np.linalg.norm(p[:, j] - p[:, parents[j]], axis=-1)))
        d = src[j] if np.linalg.norm(src[j]) > 1e-8 else first[j]
        if np.linalg.norm(d) <= 1e-8:
            d = np.array([0.0, 1.0, 0.0])
        out[j] = d / np.linalg.norm(d) * length
    return out


_MAX_TWIST_STEP = np.radians(15.0)   # how fast a carried twist relaxes back to zero, per frame
_JUMP = np.radians(30.0)             # a frame-to-frame change above this is a flip of the shortest arc


def angle_between(r1: np.ndarray, r2: np.ndarray) -> np.ndarray:
    c = (np.einsum("...ij,...ij->...", r1, r2) - 1.0) / 2.0
    return np.arccos(np.clip(c, -1.0, 1.0))


def make_continuous(r, ok, a, b, posed_len, rest_len, twist_free=True):
    """Fix in place the frames where ``r`` is undefined (``~ok``) or flips relative to the previous frame.

    The previous frame's rotation is carried forward by the smallest swing that points the bone at
    its new direction. For one-child joints (``twist_free``) the twist about the bone is invisible in
    the positions, so it is then relaxed towards the zero-twist solution by at most 15 degrees a frame:
    the shortest arc's flip near a 180-degree swing never reaches the file, and the rig returns to
    zero twist once the limb leaves that region.
    """
    n = len(r)
    if n == 0:
        return
    jump = ~ok.copy()
    jump[1:] |= angle_between(r[1:], r[:-1]) > _JUMP
    if not jump.any():
        return
    reference = r.copy()          # the zero-twist solution (valid where ok)
    modified = False
    for i in range(n):
        if not jump[i] and not modified:
            continue
        prev = r[i - 1] if i > 0 else np.eye(3)
        if posed_len[i] <= 1e-8 or rest_len <= 1e-8:
            r[i], modified = prev, True
            continue
        carried, _ = normalize(prev @ a)
        if carried @ b[i] > -1.0 + 1e-6:
            cand = shortest_arc(carried, b[i]) @ prev
        else:
            cand = half_turn(carried) @ prev
        if ok[i] and twist_free:
            d = reference[i] @ cand.T            # a rotation about b[i]
            sin = 0.5 * (b[i] @ np.array([d[2, 1] - d[1, 2], d[0, 2] - d[2, 0], d[1, 0] - d[0, 1]]))
            theta = np.arctan2(sin, (np.trace(d) - 1.0) / 2.0)
            step = float(np.clip(theta, -_MAX_TWIST_STEP, _MAX_TWIST_STEP))
            axis = b[i]
            k = skew(axis)
            twist = np.eye(3) + np.sin(step) * k + (1.0 - np.cos(step)) * (k @ k)
            cand = twist @ cand
            modified = abs(theta - step) > 1e-9
        elif ok[i]:
            # Several children: the best fit is unique (no flip to avoid); a large change is real motion.
            cand, modified = reference[i], False
        else:
            modified = True
        r[i] = cand
