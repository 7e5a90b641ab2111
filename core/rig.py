"""Fit a rig to joint positions: one rotation per joint, one fixed offset per bone, then forward kinematics.

Captured or generated joint positions have bones whose lengths change from frame to frame, and the children of
a joint with several (the pelvis: both hips and the spine; the chest: the neck and both collars) move against
each other. A rig cannot play that: it has one rotation per joint and one fixed offset per bone. :func:`fit_rig`
finds the rig that comes closest and returns its forward kinematics, which is what a BVH of the motion
reproduces exactly and what a model should learn from.

The offsets come from the motion itself: the rest directions start as the skeleton's (SMPL's T-pose) and are
then replaced, a few times, by each child's median direction in its parent's solved frame, so that the fixed
geometry of a many-child joint (how far the hips sit below and beside the spine) is the motion's own. Lengths
are the median bone lengths. The rotations are solved parents first, as the BVH exporter does (shortest arc for
one child, Kabsch for several, flip-free in time), but each bone is aimed from where the rig has already put its
joint, not from the input's joint: the error of a bone that is too long or too short then stays at that joint
instead of adding up along the chain to the hands and feet.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.bone_rotations import children, kabsch, make_continuous, normalize, rest_offsets_for, shortest_arc
from core.skeleton import Skeleton


class RigFitError(ValueError):
    """Positions a rig cannot be fitted to (wrong shape, non-finite values)."""


@dataclass
class RigFit:
    positions: np.ndarray     # (N, J, 3) forward kinematics of the fitted rig, metres
    rotations: np.ndarray     # (N, J, 3, 3) local rotations (relative to the parent's frame)
    offsets: np.ndarray       # (J, 3) fixed bone offsets in the parent's frame, metres
    error_mean_m: float       # mean / max distance between the input and the fitted joints
    error_max_m: float


def _solve(p: np.ndarray, skeleton: Skeleton, offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Local rotations ``(N, J, 3, 3)`` and the rig's joint positions ``(N, J, 3)`` (see the module docstring)."""
    n, jn = p.shape[:2]
    kids = children(skeleton)
    glob = np.zeros((n, jn, 3, 3))
    local = np.tile(np.eye(3), (n, jn, 1, 1))
    fk = np.zeros_like(p)
    fk[:, 0] = p[:, 0]
    for j in range(jn):           # parents come before their children in every skeleton here
        parent = skeleton.parents[j]
        parent_rot = np.tile(np.eye(3), (n, 1, 1)) if parent < 0 else glob[:, parent]
        if parent >= 0:
            fk[:, j] = fk[:, parent] + np.einsum("nij,j->ni", parent_rot, offsets[j])
        ch = kids[j]
        if ch:
            posed = np.einsum("nji,nkj->nki", parent_rot, p[:, ch] - fk[:, j:j + 1])
            main = int(np.argmax(np.linalg.norm(offsets[ch], axis=-1)))
            a, rest_len = normalize(offsets[ch[main]])
            b, posed_len = normalize(posed[:, main])
            if len(ch) == 1:
                ok = (b @ a > -1.0 + 1e-6) & (posed_len > 1e-8) & (rest_len > 1e-8)
                r = np.tile(np.eye(3), (n, 1, 1))
                r[ok] = shortest_arc(np.broadcast_to(a, b[ok].shape), b[ok])
                make_continuous(r, ok, a, b, posed_len, float(rest_len))
            else:
                r, degenerate = kabsch(np.broadcast_to(offsets[ch], posed.shape), posed)
                make_continuous(r, ~degenerate & (posed_len > 1e-8), a, b, posed_len, float(rest_len),
                                 twist_free=False)
            local[:, j] = r
        glob[:, j] = parent_rot @ local[:, j]
    return local, fk


def _median_offsets(p: np.ndarray, skeleton: Skeleton, rotations: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Each bone's median direction in its parent's solved global frame, at its median length."""
    n, jn = p.shape[:2]
    glob = np.zeros_like(rotations)
    out = np.zeros((jn, 3))
    for j, parent in enumerate(skeleton.parents):
        glob[:, j] = rotations[:, j] if parent < 0 else glob[:, parent] @ rotations[:, j]
        if parent < 0:
            continue
        local = np.einsum("nji,nj->ni", glob[:, parent], p[:, j] - p[:, parent])
        d = np.median(local / np.maximum(np.linalg.norm(local, axis=-1, keepdims=True), 1e-9), axis=0)
        norm = np.linalg.norm(d)
        out[j] = d / norm * lengths[j] if norm > 1e-6 else np.array([0.0, lengths[j], 0.0])
    return out


def fit_rig(positions, skeleton: Skeleton, offsets=None, refine: int = 2) -> RigFit:
    """The rig closest to ``positions`` ``(N, J, 3)``; see the module docstring.

    ``offsets`` ``(J, 3)`` fixes the rig's offsets (e.g. one dancer's, shared by all their clips) instead of
    fitting them; ``refine`` is the number of rounds that re-estimate the rest directions from the motion.
    """
    p = np.asarray(positions, dtype=np.float64)
    if p.ndim != 3 or p.shape[2] != 3 or p.shape[1] != skeleton.n_joints or p.shape[0] < 1:
        raise RigFitError(f"positions must be (frames >= 1, {skeleton.n_joints}, 3), got {p.shape}")
    if not np.isfinite(p).all():
        raise RigFitError("positions contain NaN or infinite values")
    parents = np.array(skeleton.parents)
    if offsets is None:
        lengths = np.zeros(skeleton.n_joints)
        lengths[1:] = np.median(np.linalg.norm(p[:, 1:] - p[:, parents[1:]], axis=-1), axis=0)
        off = rest_offsets_for(p, skeleton)
        off = off / np.maximum(np.linalg.norm(off, axis=-1, keepdims=True), 1e-12) * lengths[:, None]
        multi = [j for j, kids in enumerate(children(skeleton)) if len(kids) > 1]
        for _ in range(refine if multi else 0):
            rot, _ = _solve(p, skeleton, off)
            off = _median_offsets(p, skeleton, rot, lengths)
    else:
        off = np.asarray(offsets, dtype=np.float64)
        if off.shape != (skeleton.n_joints, 3) or not np.isfinite(off).all():
            raise RigFitError(f"offsets must be finite ({skeleton.n_joints}, 3), got {off.shape}")
    rot, fk = _solve(p, skeleton, off)
    err = np.linalg.norm(fk - p, axis=-1)
    return RigFit(positions=fk, rotations=rot, offsets=off, error_mean_m=float(err.mean()),
                  error_max_m=float(err.max()))


@dataclass
class OnRig:
    """Motion put on one rig (:func:`on_rig`): what is shown, exported as BVH and NPZ, with what fitting cost."""

    positions: np.ndarray     # (B, N, J, 3) the rig's forward kinematics
    offsets: np.ndarray       # (J, 3) the rig's bone offsets
    error_mean_m: float       # mean / max distance between the generated joints and the rig's, over all candidates
    error_max_m: float
    generated_bone_std_m: float   # the generated motion's own bone-length std (mean over bones, candidate 0)


def on_rig(positions, skeleton: Skeleton, offsets=None, regions=None) -> OnRig:
    """``(B, N, J, 3)`` -> the forward kinematics of one rig for all candidates (fitted to candidate 0 unless
    ``offsets`` are given; only the frames of ``regions`` ``[(a, b), ...]`` when given, the rest left as it is):
    the one motion the viewport shows and every export writes, so a BVH plays back exactly the NPZ's positions."""
    p = np.array(positions, dtype=np.float32, copy=True)
    if p.ndim != 4:
        raise RigFitError(f"positions must be (candidates, frames, {skeleton.n_joints}, 3), got {p.shape}")
    parents = np.array([max(v, 0) for v in skeleton.parents])
    lengths = np.linalg.norm(p[0].astype(np.float64) - p[0][:, parents], axis=-1)[:, 1:]
    bone_std = float(lengths.std(axis=0).mean()) if lengths.size else 0.0
    if offsets is None:
        offsets = fit_rig(p[0], skeleton).offsets
    errors = []
    for k in range(p.shape[0]):
        for a, b in (regions if regions is not None else [(0, p.shape[1])]):
            fit = fit_rig(p[k, a:b], skeleton, offsets=offsets)
            errors.append(np.linalg.norm(fit.positions - p[k, a:b], axis=-1).ravel())
            p[k, a:b] = fit.positions
    err = np.concatenate(errors) if errors else np.zeros(1)
    return OnRig(p, np.asarray(offsets, dtype=np.float64), float(err.mean()), float(err.max()), bone_std)
