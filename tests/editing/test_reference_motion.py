"""The one reference-motion loader (the CLI's keyframes / seed / warm start and the editor's Import motion)."""
from __future__ import annotations

import os

import numpy as np
import pytest

from core.data.reference_motion import ReferenceMotionError, load_reference_motion
from core.io.npz import save_motion_npz
from core.skeleton import SMPL22, SMPL24


def walk(n: int, fps: float) -> np.ndarray:
    m = np.zeros((n, SMPL22.n_joints, 3), np.float32)
    m[:, :, 0] = (np.arange(n) / fps)[:, None]          # 1 m/s along x
    return m


def test_an_npz_at_another_frame_rate_is_resampled_to_the_models(tmp_path):
    path = save_motion_npz(tmp_path / "walk60.npz", walk(120, 60.0), 60.0, SMPL22)
    got = load_reference_motion(path, 30.0, SMPL22)
    assert got.shape == (60, 22, 3) and got.dtype == np.float32
    np.testing.assert_allclose(got[:, 0, 0], np.arange(60) / 30.0, atol=1e-5)    # the same walk, in time
    same = load_reference_motion(save_motion_npz(tmp_path / "walk30.npz", walk(30, 30.0), 30.0, SMPL22),
                                 30.0, SMPL22)
    np.testing.assert_array_equal(same, walk(30, 30.0))


def test_another_skeleton_and_a_fifo_are_refused_in_words(tmp_path):
    path = save_motion_npz(tmp_path / "walk.npz", walk(10, 30.0), 30.0, SMPL22)
    with pytest.raises(ReferenceMotionError, match="22 joints; the model's skeleton .* has 24"):
        load_reference_motion(path, 30.0, SMPL24)
    fifo = tmp_path / "pipe.npz"
    os.mkfifo(fifo)
    with pytest.raises(ReferenceMotionError, match="pipe.npz"):
        load_reference_motion(fifo, 30.0, SMPL22)          # refused without being opened (no hang)
    with pytest.raises(ReferenceMotionError, match="does not exist"):
        load_reference_motion(tmp_path / "none.npz", 30.0, SMPL22)
