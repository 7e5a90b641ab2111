"""The tempo check's pace measures, anchored on a motion played at known rates."""
from __future__ import annotations

import numpy as np
import pytest

from core.evaluation.tempo import mean_joint_speed, pace, played_at, ratio_summary, speed_centroid


def _bobbing(freq_hz: float, n: int = 600) -> np.ndarray:
    """Every joint moves along z with a speed that rises and falls ``freq_hz`` times a second."""
    t = np.arange(n) / 30.0
    phase = 2 * np.pi * freq_hz * t
    z = (phase - np.sin(phase)) / (2 * np.pi) * 0.4
    p = np.zeros((n, 22, 3))
    p[:, :, 2] = z[:, None]
    return p


def test_played_faster_the_speed_scales_with_the_rate():
    p = _bobbing(1.0)
    slow, fast = played_at(p, 0, 200, 0.8), played_at(p, 0, 200, 1.25)
    assert mean_joint_speed(fast) / mean_joint_speed(slow) == pytest.approx(1.5625, rel=0.02)
    assert played_at(p, 590, 200, 1.25).shape == (200, 22, 3)          # moved back to fit


def test_the_speed_centroid_finds_the_pulse():
    assert speed_centroid(_bobbing(1.0)) == pytest.approx(1.0, abs=0.1)
    assert speed_centroid(_bobbing(2.0)) == pytest.approx(2.0, abs=0.15)
    assert np.isnan(speed_centroid(np.zeros((100, 22, 3))))


def test_ratios_are_averaged_per_song_before_the_standard_error():
    slow = [pace(_bobbing(1.0)), pace(_bobbing(1.0)), pace(_bobbing(1.0))]
    fast = [pace(_bobbing(2.0)), pace(_bobbing(2.0)), pace(_bobbing(1.0))]
    r = ratio_summary(slow, fast, ["a", "a", "b"])
    assert r["speed_centroid"]["groups"] == 2
    assert r["speed_centroid"]["ratio"] == pytest.approx((2.0 + 1.0) / 2, abs=0.1)
