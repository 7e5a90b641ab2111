"""BVH export: joint positions -> a rig with per-joint rotations that Blender, MotionBuilder and friends import.

What the file holds
-------------------
* ``HIERARCHY``: one ``ROOT`` (the skeleton's joint 0) and a ``JOINT`` per other joint, in depth-first
  order; every leaf gets an ``End Site`` (its own bone direction continued, half its length, at least 5 cm).
* Rest pose (the ``OFFSET`` lines): the skeleton's rest directions (``skeleton.rest_offsets``, the SMPL
  T-pose-like rest for SMPL22/24, or ``rest_offsets=`` when given) scaled to the *mean* bone lengths of the
  motion. The root's OFFSET is ``(0, mean root height, 0)`` so the rest pose stands on the floor.
* Channels: the root has ``Xposition Yposition Zposition Zrotation Xrotation Yrotation``; every other joint
  ``Zrotation Xrotation Yrotation`` (with ``exact_positions=True`` also ``Xposition Yposition Zposition``
  first). Rotation order: intrinsic Z, then X, then Y (the matrix is ``Rz @ Rx @ Ry``), the order of the
  channel list, which is how Blender and bvh readers interpret it. Angles in degrees, unwrapped for
  continuity so that interpolating between frames never spins the long way round.
* Axes and units: Y up, the character faces +Z, its left is +X (the project's convention); lengths in
  metres (``units="m"``, Blender's own unit) or centimetres (``units="cm"``, the common mocap unit).

The BVH grammar has no comments (many readers fail on them), so units, axes, the rotation order, the
rest pose and the measured export error go into a JSON sidecar ``<file>.bvh.json``.

How rotations are solved
------------------------
Per frame, parents first, each joint's rotation relative to its parent is the one that takes the rest
offset(s) of its children to their posed directions (seen in the parent's frame):

* one child: the shortest arc (swing) from the rest direction, i.e. zero twist relative to the parent;
  this is smooth in time and deterministic. Near a 180-degree swing the shortest arc is ill-defined, so
  there (and for zero-length bones) the previous frame's rotation is carried forward by the smallest
  correction, which keeps the animation free of flips;
* several children (pelvis, spine3): the best-fit rotation of the child offsets (Kabsch / SVD); if the
  children are collinear it falls back to the one-child rule;
* leaves: no rotation (nothing below them to place).

With constant bone lengths (any rig-driven or FK-made motion) the joint positions are reproduced
exactly (to the printed precision, micrometres). Generated motion has slightly varying bone lengths;
fixed offsets can then only match directions, and the residual is reported (``BvhExport.max_error_m``).
``exact_positions=True`` writes translation channels on every joint as well, which reproduces every
position exactly at the cost of a rig whose bones stretch (Blender supports location channels on any
bone).
"""
from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from core.bone_rotations import (
    RestOffsetsError,
    children,
    kabsch,
    make_continuous,
    normalize,
    rest_offsets_for,
    shortest_arc,
)
from core.io.atomic import atomic_write, atomic_write_text
from core.skeleton import Skeleton

_UNITS = {"m": 1.0, "cm": 100.0}


class BvhExportError(ValueError):
    """The motion cannot be exported as BVH; the message says why."""


@dataclass(frozen=True)
class BvhExport:
    """What :func:`positions_to_bvh` wrote."""

    path: Path
    sidecar_path: Path
    max_error_m: float           # largest joint position error of the written file (any frame), metres
    rest_offsets_m: np.ndarray   # (J, 3) the OFFSETs written, in metres
    exact_positions: bool


# --- Euler angles, the BVH channels' form (batched over leading axes) --------------------------

def _rot_z(a):
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2)


def _rot_x(a):
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2)


def _rot_y(a):
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2)


def euler_zxy_to_matrix(angles_rad: np.ndarray) -> np.ndarray:
    """``(..., 3)`` angles (z, x, y) in radians -> ``Rz @ Rx @ Ry``."""
    return _rot_z(angles_rad[..., 0]) @ _rot_x(angles_rad[..., 1]) @ _rot_y(angles_rad[..., 2])


def matrix_to_euler_zxy(r: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` -> (z, x, y) radians with ``R = Rz @ Rx @ Ry``, x in [-pi/2, pi/2]."""
    x = np.arctan2(r[..., 2, 1], np.hypot(r[..., 2, 0], r[..., 2, 2]))
    y = np.arctan2(-r[..., 2, 0], r[..., 2, 2])
    z = np.arctan2(-r[..., 0, 1], r[..., 1, 1])
    lock = np.hypot(r[..., 2, 0], r[..., 2, 2]) < 1e-7
    if np.any(lock):
        # Gimbal lock (x = +-90 deg): only z +- y is defined; put it all in z.
        sx = np.sign(r[..., 2, 1])
        y = np.where(lock, 0.0, y)
        z = np.where(lock, np.arctan2(r[..., 1, 0], r[..., 0, 0]), z)
        x = np.where(lock, sx * np.pi / 2, x)
    return np.stack([z, x, y], -1)


def _continuous_euler(r: np.ndarray) -> np.ndarray:
    """``(N, J, 3, 3)`` -> ``(N, J, 3)`` ZXY angles, choosing per frame the equivalent angle set nearest the last."""
    e = matrix_to_euler_zxy(r)
    alt = np.stack([e[..., 0] + np.pi, np.pi - e[..., 1], e[..., 2] + np.pi], -1)
    out = np.empty_like(e)
    out[0] = e[0]
    two_pi = 2.0 * np.pi
    for i in range(1, len(e)):
        prev = out[i - 1]
        best = None
        for cand in (e[i], alt[i]):
            c = cand + two_pi * np.round((prev - cand) / two_pi)
            cost = np.abs(c - prev).sum(-1)
            if best is None:
                best, best_cost = c, cost
            else:
                take = cost < best_cost - 1e-12
                best = np.where(take[:, None], c, best)
                best_cost = np.minimum(cost, best_cost)
        out[i] = best
    return out


# --- solving (the bone-aiming maths is core.bone_rotations', shared with core.rig) -----------

def _solve_local_rotations(p: np.ndarray, skeleton: Skeleton, offsets: np.ndarray) -> np.ndarray:
    """Local rotations ``(N, J, 3, 3)`` (relative to the parent's frame)."""
    n, jn = p.shape[:2]
    kids = children(skeleton)
    glob = np.zeros((n, jn, 3, 3))
    local = np.tile(np.eye(3), (n, jn, 1, 1))
    for j in range(jn):
        parent = skeleton.parents[j]
        parent_rot = np.tile(np.eye(3), (n, 1, 1)) if parent < 0 else glob[:, parent]
        ch = kids[j]
        if ch:
            # Posed child offsets seen in the parent's frame.
            posed = np.einsum("nji,nkj->nki", parent_rot, p[:, ch] - p[:, j:j + 1])
            rest = np.broadcast_to(offsets[ch], posed.shape)
            # Fallback direction for degenerate frames: the longest child bone.
            main = int(np.argmax(np.linalg.norm(offsets[ch], axis=-1)))
            a, rest_len = normalize(offsets[ch[main]])
            b, posed_len = normalize(posed[:, main])
            if len(ch) == 1:
                cos = b @ a
                ok = (cos > -1.0 + 1e-6) & (posed_len > 1e-8) & (rest_len > 1e-8)
                r = np.tile(np.eye(3), (n, 1, 1))
                r[ok] = shortest_arc(np.broadcast_to(a, b[ok].shape), b[ok])
                make_continuous(r, ok, a, b, posed_len, float(rest_len))
            else:
                r, degenerate = kabsch(rest, posed)
                ok = ~degenerate & (posed_len > 1e-8)
                make_continuous(r, ok, a, b, posed_len, float(rest_len), twist_free=False)
            local[:, j] = r
        glob[:, j] = parent_rot @ local[:, j]
    return local


def forward_kinematics(root_pos: np.ndarray, local: np.ndarray, offsets: np.ndarray, skeleton: Skeleton,
                       local_pos: np.ndarray | None = None) -> np.ndarray:
    """BVH forward kinematics: ``(N, 3)`` root positions and ``(N, J, 3, 3)`` local rotations -> ``(N, J, 3)``.

    ``local_pos`` ``(N, J, 3)`` replaces the fixed offsets when translation channels are written.
    """
    n, jn = local.shape[:2]
    glob = np.zeros_like(local)
    out = np.zeros((n, jn, 3))
    for j, parent in enumerate(skeleton.parents):
        if parent < 0:
            glob[:, j] = local[:, j]
            out[:, j] = root_pos
        else:
            glob[:, j] = glob[:, parent] @ local[:, j]
            off = offsets[j] if local_pos is None else local_pos[:, j]
            out[:, j] = out[:, parent] + np.einsum("nij,nj->ni", glob[:, parent], np.broadcast_to(off, (n, 3)))
    return out


# --- writing ------------------------------------------------------------------------------------

def _bvh_names(skeleton: Skeleton) -> list[str]:
    names = [re.sub(r"[^A-Za-z0-9_.:-]+", "_", n) or f"joint{i}" for i, n in enumerate(skeleton.joint_names)]
    seen: dict[str, int] = {}
    for i, n in enumerate(names):
        if n in seen:
            names[i] = f"{n}_{i}"
        seen[names[i]] = i
    return names


def _dfs_order(skeleton: Skeleton) -> list[int]:
    kids = children(skeleton)
    order, stack = [], [0]
    while stack:
        j = stack.pop()
        order.append(j)
        stack.extend(reversed(kids[j]))
    return order


def positions_to_bvh(positions, skeleton: Skeleton, fps: float, path: str | os.PathLike, rest_offsets=None,
                     units: str = "m", exact_positions: bool = False) -> BvhExport:
    """Write ``positions`` ``(N, J, 3)`` (metres, Y up, facing +Z) as a BVH file plus ``<path>.json`` sidecar.

    See the module docstring for the channel layout, rotation order and rest pose. Both files are
    written atomically. Returns a :class:`BvhExport` with the largest position error of the written
    file (computed by running the file's own forward kinematics on the rounded numbers).
    """
    p = np.asarray(positions, dtype=np.float64)
    if p.ndim != 3 or p.shape[2] != 3:
        raise BvhExportError(f"positions must have shape (frames, joints, 3), not {p.shape}")
    if p.shape[0] < 1:
        raise BvhExportError("the motion has no frames")
    if p.shape[1] != skeleton.n_joints:
        raise BvhExportError(f"positions have {p.shape[1]} joints but skeleton {skeleton.name!r} has "
                             f"{skeleton.n_joints}")
    if not np.all(np.isfinite(p)):
        raise BvhExportError("the motion contains NaN or infinite positions")
    if not (isinstance(fps, (int, float, np.number)) and float(fps) > 0):
        raise BvhExportError(f"fps must be a positive number, not {fps!r}")
    if units not in _UNITS:
        raise BvhExportError(f"units must be 'm' or 'cm', not {units!r}")
    scale = _UNITS[units]
    path = Path(path)

    try:
        offsets = rest_offsets_for(p, skeleton, rest_offsets)
    except RestOffsetsError as e:
        raise BvhExportError(str(e)) from None
    local = _solve_local_rotations(p, skeleton, offsets)
    euler_deg = np.degrees(_continuous_euler(local))
    parents = np.array(skeleton.parents)
    root_offset = np.array([0.0, float(np.mean(p[:, 0, 1])), 0.0])

    # Local translations (parent frame) for exact_positions, from the solved global rotations.
    local_pos = None
    if exact_positions:
        glob = np.zeros_like(local)
        local_pos = np.zeros_like(p)
        for j, par in enumerate(skeleton.parents):
            glob[:, j] = local[:, j] if par < 0 else glob[:, par] @ local[:, j]
            if par >= 0:
                local_pos[:, j] = np.einsum("nji,nj->ni", glob[:, par], p[:, j] - p[:, par])

    order = _dfs_order(skeleton)
    names = _bvh_names(skeleton)
    kids = children(skeleton)
    # Lengths: 8 decimals in metres / 6 in centimetres (10 nm); angles: 6 decimals of a degree.
    pos_decimals = 8 if units == "m" else 6
    fmt = f"{{:.{pos_decimals}f}}"

    # Columns of the MOTION block, in hierarchy order.
    columns, decimals = [], []
    for j in order:
        if j == 0:
            columns.append(p[:, 0] * scale)
            decimals += [pos_decimals] * 3
        elif exact_positions:
            columns.append(local_pos[:, j] * scale)
            decimals += [pos_decimals] * 3
        columns.append(euler_deg[:, j])
        decimals += [6] * 3
    motion = np.concatenate(columns, axis=1)
    decimals = np.array(decimals)

    lines = ["HIERARCHY"]

    def emit(j: int, depth: int):
        ind = "\t" * depth
        if j == 0:
            off = root_offset * scale
            lines.append(f"ROOT {names[j]}")
            chans = "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"
        else:
            off = offsets[j] * scale
            lines.append(f"{ind}JOINT {names[j]}")
            chans = ("CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation" if exact_positions
                     else "CHANNELS 3 Zrotation Xrotation Yrotation")
        lines.append(f"{ind}{{")
        lines.append(f"{ind}\tOFFSET " + " ".join(fmt.format(v) for v in off))
        lines.append(f"{ind}\t{chans}")
        if kids[j]:
            for c in kids[j]:
                emit(c, depth + 1)
        else:
            d, length = normalize(offsets[j] if j > 0 else np.array([0.0, 1.0, 0.0]))
            end = d * max(0.5 * float(length), 0.05) * scale
            lines.append(f"{ind}\tEnd Site")
            lines.append(f"{ind}\t{{")
            lines.append(f"{ind}\t\tOFFSET " + " ".join(fmt.format(v) for v in end))
            lines.append(f"{ind}\t}}")
        lines.append(f"{ind}}}")

    emit(0, 0)
    lines += ["MOTION", f"Frames: {len(p)}", f"Frame Time: {1.0 / float(fps):.8f}"]

    # Measure the error of what was written, from the rounded numbers.
    written = np.stack([np.round(motion[:, c], d) for c, d in enumerate(decimals)], axis=1)
    col = 0
    root_pos = np.zeros((len(p), 3))
    ang = np.zeros((len(p), skeleton.n_joints, 3))
    lp = np.zeros_like(p) if exact_positions else None
    for j in order:
        if j == 0:
            root_pos = written[:, col:col + 3] / scale
            col += 3
        elif exact_positions:
            lp[:, j] = written[:, col:col + 3] / scale
            col += 3
        ang[:, j] = written[:, col:col + 3]
        col += 3
    rounded_offsets = np.round(offsets * scale, pos_decimals) / scale
    recon = forward_kinematics(root_pos, euler_zxy_to_matrix(np.radians(ang)), rounded_offsets, skeleton, lp)
    max_error = float(np.max(np.linalg.norm(recon - p, axis=-1)))
    lengths = np.linalg.norm(p - p[:, np.maximum(parents, 0)], axis=-1)[:, 1:]

    sidecar = Path(str(path) + ".json")
    sidecar_text = json.dumps({
        "format": "mofusion-bvh-sidecar",
        "bvh": path.name,
        "units": units,
        "axes": "Y up, character faces +Z, its left is +X",
        "fps": float(fps),
        "frames": int(len(p)),
        "rotation_order": "ZXY intrinsic (channels Zrotation Xrotation Yrotation; matrix Rz @ Rx @ Ry), degrees",
        "root_channels": "Xposition Yposition Zposition Zrotation Xrotation Yrotation",
        "joint_channels": ("Xposition Yposition Zposition Zrotation Xrotation Yrotation" if exact_positions
                           else "Zrotation Xrotation Yrotation"),
        "exact_positions": bool(exact_positions),
        "rest_pose": ("skeleton rest directions scaled to the motion's mean bone lengths; root OFFSET is "
                      "(0, mean root height, 0)"),
        "rest_offsets_m": offsets.tolist(),
        "joint_names": names,
        "skeleton": skeleton.to_dict(),
        "max_position_error_m": max_error,
        "bone_length_variation_max_m": float(np.max(lengths.max(0) - lengths.min(0))) if lengths.size else 0.0,
    }, indent=2) + "\n"
    # The pair is one save: the BVH is written and synced, then the sidecar committed, then the BVH; a full
    # disk or a read-only folder at any write leaves both previous files as they were.
    with atomic_write(path, "w", encoding="ascii") as f:
        f.write("\n".join(lines) + "\n")
        np.savetxt(f, motion, fmt=[f"%.{d}f" for d in decimals], delimiter=" ")
        f.flush()
        os.fsync(f.fileno())
        atomic_write_text(sidecar, sidecar_text)
    return BvhExport(path=path, sidecar_path=sidecar, max_error_m=max_error, rest_offsets_m=offsets,
                     exact_positions=bool(exact_positions))
