"""A reference motion read for the model: one loader for ``mofusion sample`` (keyframes, seed frames, warm
start) and for the editor's *Import motion*.

Our NPZ files and every supported mocap format (``core.data.loaders.load_motion``) come back as world joint
positions at the model's frame rate: an NPZ recorded at another rate is resampled (linearly in time), a mocap
file is resampled by its loader. A file with another number of joints than the model's skeleton is refused.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np


class ReferenceMotionError(ValueError):
    """A reference motion that cannot be used: the message names the file and what is wrong."""


def resample_to_fps(positions: np.ndarray, src_fps: float, fps: float) -> np.ndarray:
    """``(N, J, 3)`` at ``src_fps`` -> the same span at ``fps`` (linear in time; unchanged when equal)."""
    if abs(src_fps - fps) <= 1e-3:
        return positions
    from core.data.rotations import resample_linear
    n_out = max(1, int(round(positions.shape[0] * fps / src_fps)))
    return resample_linear(np.arange(positions.shape[0]) / src_fps, positions, np.arange(n_out) / fps)


def load_reference_motion(path: str | Path, fps: float, skeleton) -> np.ndarray:
    """``(N, J, 3)`` float32 world positions of ``path`` at ``fps`` for a model of ``skeleton``.

    An NPZ holding candidates ``(B, N, J, 3)`` gives its first. Raises :class:`ReferenceMotionError` for a
    file that is missing, not a regular file (a FIFO is never opened), or of another skeleton; a malformed
    file raises its loader's ``ValueError`` (``MotionFormatError``)."""
    from core.limits import check_regular_file
    p = Path(path)
    check_regular_file(p, p.name, ReferenceMotionError)
    if p.suffix.lower() == ".npz":
        from core.io.npz import load_motion_npz
        positions, src_fps, _, _ = load_motion_npz(p)
        if positions.ndim == 4:
            positions = positions[0]
        positions = resample_to_fps(np.asarray(positions), float(src_fps), float(fps))
    else:
        from core.data.loaders import load_motion
        positions = load_motion(p, fps=fps).positions
    if positions.shape[1] != skeleton.n_joints:
        raise ReferenceMotionError(f"{p.name} has {positions.shape[1]} joints; the model's skeleton "
                                   f"{skeleton.name!r} has {skeleton.n_joints}")
    return np.asarray(positions, dtype=np.float32)
