"""The salsa takes: the conversion's T-pose dropped, a person's size, played at the measured 60 fps."""
from __future__ import annotations

import numpy as np
import pytest

from core.data.body_checks import body_measures, forward_sway_hz
from core.data.bvh import load_bvh
from core.data.cmu_salsa import SOURCE_FPS, load_cmu_salsa, salsa_take
from core.data.format_error import MotionFormatError
from core.data.retarget import IDX


@pytest.fixture(scope="module")
def take(shared_data):
    return shared_data / "motion" / "cmu_salsa" / "61_05_scaled.bvh"


def wrists_apart(p: np.ndarray) -> np.ndarray:
    return np.linalg.norm(p[:, IDX["left_wrist"]] - p[:, IDX["right_wrist"]], axis=-1)


def test_the_t_pose_frame_is_dropped(take):
    raw = load_bvh(take, fps=120, units=1.0, up="y", source_fps=120)     # every file frame, T-pose first
    clip = load_cmu_salsa(take, fps=120, source_fps=120, scale=1.0)
    assert raw.n_frames == clip.n_frames + 1
    # arms spread: the T-pose's wrists are farther apart than in any frame of the dance
    assert wrists_apart(raw.positions[:1])[0] > 0.85 > wrists_apart(clip.positions).max()
    # the take itself is unchanged: its frames are the raw file's from frame 1 on (up to the facing turn)
    np.testing.assert_allclose(wrists_apart(clip.positions), wrists_apart(raw.positions[1:]), atol=1e-4)


def test_a_take_is_a_person_of_a_persons_size_at_60_fps(take):
    clip = load_cmu_salsa(take, fps=30)
    m = body_measures(clip.positions)
    assert 1.65 < m["height_m"] < 1.75 and 0.75 < m["leg_m"] < 0.85
    assert clip.meta["source_fps"] == pytest.approx(SOURCE_FPS)
    # a basic sways forward and back once in eight beats: at 60 fps that is a salsa's 160-220 BPM
    assert 160 <= forward_sway_hz(clip.positions, 30) * 60 * 8 <= 220
    assert salsa_take(take) == ("05", "follow")


def test_a_file_that_is_not_a_salsa_take_is_refused(tmp_path):
    with pytest.raises(MotionFormatError, match="not a CMU salsa take"):
        load_cmu_salsa(tmp_path / "walk.bvh")


def test_dropping_more_frames_than_a_file_has_is_refused(take):
    with pytest.raises(MotionFormatError, match="first_frame 100000 leaves fewer than two"):
        load_bvh(take, first_frame=100000)
