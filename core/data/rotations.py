"""Rotation helpers in numpy: quaternions (w, x, y, z), axis-angle, Euler angles and matrices.

All functions are batched over leading axes. Matrices act on column vectors (``v' = R @ v``), so a
product ``A @ B`` applies ``B`` first. Quaternions are unit quaternions in (w, x, y, z) order, the order
of DeepMimic's files; ``quat_to_matrix(q) @ v`` equals the quaternion rotation ``q v q*``.
"""
from __future__ import annotations

import numpy as np

_EPS = 1e-12


def quat_normalize(q: np.ndarray) -> np.ndarray:
    """Unit quaternions; an all-zero quaternion becomes the identity rather than NaN."""
    q = np.asarray(q, dtype=np.float64)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    ident = np.zeros_like(q)
    ident[..., 0] = 1.0
    return np.where(n > _EPS, q / np.maximum(n, _EPS), ident)


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` (apply ``b`` first, then ``a``)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ], axis=-1)


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """``(..., 4)`` (w, x, y, z) -> ``(..., 3, 3)``; the input is normalised first."""
    w, x, y, z = np.moveaxis(quat_normalize(q), -1, 0)
    m = np.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    ], axis=-1)
    return m.reshape(m.shape[:-1] + (3, 3))


def matrix_to_quat(m: np.ndarray) -> np.ndarray:
    """``(..., 3, 3)`` rotation matrices -> ``(..., 4)`` unit quaternions with w >= 0 (Shepperd's method)."""
    m = np.asarray(m, dtype=np.float64)
    batch = m.shape[:-2]
    m = m.reshape(-1, 3, 3)
    tr = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    # Four candidate formulas; pick per matrix the one with the largest (best-conditioned) divisor.
    cand = np.stack([tr, m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]], axis=-1)
    pick = np.argmax(cand, axis=-1)
    q = np.empty((m.shape[0], 4))
    for k in range(4):
        sel = pick == k
        if not sel.any():
            continue
        r = m[sel]
        if k == 0:
            s = np.sqrt(np.maximum(1.0 + r[:, 0, 0] + r[:, 1, 1] + r[:, 2, 2], _EPS)) * 2
            q[sel] = np.stack([0.25 * s, (r[:, 2, 1] - r[:, 1, 2]) / s, (r[:, 0, 2] - r[:, 2, 0]) / s,
                               (r[:, 1, 0] - r[:, 0, 1]) / s], axis=-1)
        elif k == 1:
            s = np.sqrt(np.maximum(1.0 + r[:, 0, 0] - r[:, 1, 1] - r[:, 2, 2], _EPS)) * 2
            q[sel] = np.stack([(r[:, 2, 1] - r[:, 1, 2]) / s, 0.25 * s, (r[:, 0, 1] + r[:, 1, 0]) / s,
                               (r[:, 0, 2] + r[:, 2, 0]) / s], axis=-1)
        elif k == 2:
            s = np.sqrt(np.maximum(1.0 + r[:, 1, 1] - r[:, 0, 0] - r[:, 2, 2], _EPS)) * 2
            q[sel] = np.stack([(r[:, 0, 2] - r[:, 2, 0]) / s, (r[:, 0, 1] + r[:, 1, 0]) / s, 0.25 * s,
                               (r[:, 1, 2] + r[:, 2, 1]) / s], axis=-1)
        else:
            s = np.sqrt(np.maximum(1.0 + r[:, 2, 2] - r[:, 0, 0] - r[:, 1, 1], _EPS)) * 2
            q[sel] = np.stack([(r[:, 1, 0] - r[:, 0, 1]) / s, (r[:, 0, 2] + r[:, 2, 0]) / s,
                               (r[:, 1, 2] + r[:, 2, 1]) / s, 0.25 * s], axis=-1)
    q = quat_normalize(q)
    q = np.where(q[:, :1] < 0, -q, q)
    return q.reshape(batch + (4,))


def axis_angle_to_matrix(aa: np.ndarray) -> np.ndarray:
    """``(..., 3)`` rotation vectors (axis * angle in radians) -> ``(..., 3, 3)`` (Rodrigues)."""
    aa = np.asarray(aa, dtype=np.float64)
    angle = np.linalg.norm(aa, axis=-1, keepdims=True)
    axis = aa / np.maximum(angle, _EPS)
    x, y, z = np.moveaxis(axis, -1, 0)
    zero = np.zeros_like(x)
    k = np.stack([zero, -z, y, z, zero, -x, -y, x, zero], axis=-1).reshape(aa.shape[:-1] + (3, 3))
    s = np.sin(angle)[..., None]
    c = np.cos(angle)[..., None]
    eye = np.broadcast_to(np.eye(3), k.shape)
    return eye + s * k + (1 - c) * (k @ k)


def matrix_to_axis_angle(m: np.ndarray) -> np.ndarray:
    """``(..., 3, 3)`` -> ``(..., 3)`` rotation vectors with angles in [0, pi]."""
    return quat_to_axis_angle(matrix_to_quat(m))


def axis_angle_to_quat(aa: np.ndarray) -> np.ndarray:
    aa = np.asarray(aa, dtype=np.float64)
    angle = np.linalg.norm(aa, axis=-1, keepdims=True)
    axis = aa / np.maximum(angle, _EPS)
    return np.concatenate([np.cos(angle / 2), axis * np.sin(angle / 2)], axis=-1)


def quat_to_axis_angle(q: np.ndarray) -> np.ndarray:
    q = quat_normalize(q)
    q = np.where(q[..., :1] < 0, -q, q)
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    angle = 2 * np.arctan2(s, q[..., :1])
    return v / np.maximum(s, _EPS) * angle


_AXES = {"x": 0, "y": 1, "z": 2}


def axis_rotation(axis: str, angle: np.ndarray) -> np.ndarray:
    """Rotation matrices about one coordinate axis ('x', 'y' or 'z') by ``angle`` radians."""
    angle = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(angle), np.sin(angle)
    one, zero = np.ones_like(angle), np.zeros_like(angle)
    a = axis.lower()
    if a == "x":
        m = [one, zero, zero, zero, c, -s, zero, s, c]
    elif a == "y":
        m = [c, zero, s, zero, one, zero, -s, zero, c]
    elif a == "z":
        m = [c, -s, zero, s, c, zero, zero, zero, one]
    else:
        raise ValueError(f"unknown rotation axis {axis!r}; use x, y or z")
    return np.stack(m, axis=-1).reshape(angle.shape + (3, 3))


def euler_to_matrix(angles: np.ndarray, order: str, degrees: bool = False, intrinsic: bool = True) -> np.ndarray:
    """``(..., k)`` angles about the axes named in ``order`` (e.g. "ZXY", k = len(order)) -> ``(..., 3, 3)``.

    ``intrinsic=True`` (the BVH convention): ``R = R[order[0]] @ R[order[1]] @ ...``, each rotation about
    the axes already moved by the previous ones. ``intrinsic=False`` (the Acclaim ASF/AMC convention):
    rotations about the fixed axes applied in the listed order, ``R = ... @ R[order[1]] @ R[order[0]]``.
    """
    angles = np.asarray(angles, dtype=np.float64)
    if angles.shape[-1] != len(order):
        raise ValueError(f"Euler order {order!r} needs {len(order)} angles, got {angles.shape[-1]}")
    if degrees:
        angles = np.deg2rad(angles)
    out = np.broadcast_to(np.eye(3), angles.shape[:-1] + (3, 3)).copy()
    for i, ax in enumerate(order):
        r = axis_rotation(ax, angles[..., i])
        out = out @ r if intrinsic else r @ out
    return out


def quat_slerp(q0: np.ndarray, q1: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Spherical interpolation along the shorter arc; ``t`` broadcasts against ``q0[..., 0]``."""
    q0 = quat_normalize(q0)
    q1 = quat_normalize(q1)
    t = np.asarray(t, dtype=np.float64)[..., None]
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0, -q1, q1)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin_t = np.sin(theta)
    near = sin_t < 1e-6  # nearly equal: plain lerp is exact enough and avoids 0/0
    w0 = np.where(near, 1 - t, np.sin((1 - t) * theta) / np.where(near, 1.0, sin_t))
    w1 = np.where(near, t, np.sin(t * theta) / np.where(near, 1.0, sin_t))
    return quat_normalize(w0 * q0 + w1 * q1)


def sample_times(times: np.ndarray, t_out: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each output time: the source frame before it, the one after, and the blend weight in [0, 1]."""
    times = np.asarray(times, dtype=np.float64)
    t_out = np.clip(np.asarray(t_out, dtype=np.float64), times[0], times[-1])
    if len(times) == 1:
        zero = np.zeros(t_out.shape, dtype=np.int64)
        return zero, zero, np.zeros(t_out.shape)
    hi = np.clip(np.searchsorted(times, t_out, side="right"), 1, len(times) - 1)
    lo = hi - 1
    span = times[hi] - times[lo]
    w = np.where(span > 0, (t_out - times[lo]) / np.where(span > 0, span, 1.0), 0.0)
    return lo, hi, np.clip(w, 0.0, 1.0)


def resample_linear(times: np.ndarray, values: np.ndarray, t_out: np.ndarray) -> np.ndarray:
    """Linear interpolation of ``values`` (frames on axis 0) at ``t_out``."""
    values = np.asarray(values, dtype=np.float64)
    lo, hi, w = sample_times(times, t_out)
    w = w.reshape((-1,) + (1,) * (values.ndim - 1))
    return values[lo] * (1 - w) + values[hi] * w


def resample_quats(times: np.ndarray, quats: np.ndarray, t_out: np.ndarray) -> np.ndarray:
    """Slerp of quaternions ``(frames, ..., 4)`` at ``t_out``."""
    quats = np.asarray(quats, dtype=np.float64)
    lo, hi, w = sample_times(times, t_out)
    w = w.reshape((-1,) + (1,) * (quats.ndim - 2))
    return quat_slerp(quats[lo], quats[hi], w)
