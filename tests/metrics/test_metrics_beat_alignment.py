"""BAS on constructed motions whose kinematic beats are known exactly (MoFusion eq. 10, sigma = 3 frames)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from metric_motions import from_speeds, still

from core.metrics import MetricError, bas_bailando, bas_fact, motion_beat_frames, motion_beats
from core.metrics.beat_alignment import fact_order

FPS = 30.0
PERIOD = 15  # frames between kinematic beats (0.5 s)
# Speed out of frame k: a cosine with minima at k = 7, 22, ..., 142. With 150 speeds the ends sit on maxima,
# so Bailando's Gaussian smoothing (reflecting borders) keeps the minima exactly where they are.
SPEEDS = 0.02 * (1.0 - 0.5 * np.cos(2 * np.pi * (np.arange(150) - 7) / PERIOD))
BAILANDO_BEATS = np.arange(7, 150, PERIOD)  # minima of the speed out of frame k
FACT_BEATS = BAILANDO_BEATS + 1             # FACT's envelope is the speed into frame i


@pytest.fixture(scope="module")
def motion():
    return from_speeds(SPEEDS)


def seconds(frames):
    return np.asarray(frames, dtype=float) / FPS


def test_motion_beats_follow_each_definitions_indexing(motion):
    np.testing.assert_array_equal(motion_beat_frames(motion, FPS, smooth=False), FACT_BEATS)
    np.testing.assert_array_equal(motion_beat_frames(motion, FPS, smooth=True), BAILANDO_BEATS)
    np.testing.assert_allclose(motion_beats(motion, FPS, smooth=True), BAILANDO_BEATS / FPS)
    assert fact_order(60) == 10 and fact_order(30) == 5


def test_beats_exactly_on_music_score_one(motion):
    assert bas_fact(motion, seconds(FACT_BEATS), FPS) == pytest.approx(1.0)
    assert bas_bailando(motion, seconds(BAILANDO_BEATS), FPS) == pytest.approx(1.0)


def test_beats_offset_by_sigma_score_exp_minus_half(motion):
    assert bas_fact(motion, seconds(FACT_BEATS + 3), FPS) == pytest.approx(math.exp(-0.5))
    assert bas_bailando(motion, seconds(BAILANDO_BEATS + 3), FPS) == pytest.approx(math.exp(-0.5))


def test_extra_motion_beats_cost_under_fact_only(motion):
    # Music on every other kinematic beat: 5 of FACT's 10 motion beats sit 15 frames from any music beat.
    fact = bas_fact(motion, seconds(FACT_BEATS[::2]), FPS)
    assert fact == pytest.approx((5 * 1.0 + 5 * math.exp(-15 ** 2 / 18)) / 10)
    assert fact == pytest.approx(0.5, abs=1e-4)
    assert bas_bailando(motion, seconds(BAILANDO_BEATS[::2]), FPS) == pytest.approx(1.0)


def test_smoothing_removes_jitter_minima_that_fact_counts():
    jitter = SPEEDS + 0.002 * (np.arange(150) % 2)  # a 1-frame wiggle on top of the beats
    m = from_speeds(jitter)
    assert len(motion_beat_frames(m, FPS, smooth=False, order=1)) > 2 * len(BAILANDO_BEATS)
    np.testing.assert_array_equal(motion_beat_frames(m, FPS, smooth=True), BAILANDO_BEATS)


def test_music_beats_outside_the_motion_are_ignored(motion):
    beats = np.concatenate([seconds(FACT_BEATS), [-1.0, 100.0]])
    assert bas_fact(motion, beats, FPS) == pytest.approx(1.0)


def test_still_motion_has_no_beat_and_scores_zero():
    m = still(60)
    assert motion_beat_frames(m, FPS).size == 0
    assert bas_fact(m, [0.5, 1.0], FPS) == 0.0
    assert bas_bailando(m, [0.5, 1.0], FPS) == 0.0


def test_bad_inputs_raise_metric_errors(motion):
    with pytest.raises(MetricError, match="no music beat"):
        bas_fact(motion, [50.0], FPS)
    with pytest.raises(MetricError, match="frames, joints, 3"):
        bas_bailando(np.zeros((10, 3)), [0.1], FPS)
    with pytest.raises(MetricError, match="fps"):
        bas_fact(motion, [0.1], fps=0)


def test_kinematic_beats_are_scipys_strict_local_minima():
    """The beats are exactly ``scipy.signal.argrelextrema(env, np.less, order)`` of the speed envelope, plateaus and
    edges included, for both definitions (the numpy search replaced scipy.signal's import)."""
    from scipy.ndimage import gaussian_filter
    from scipy.signal import argrelextrema

    from core.metrics.beat_alignment import BAILANDO_SMOOTH_SIGMA, speed_envelope
    rng = np.random.default_rng(3)
    for trial in range(20):
        speeds = np.round(rng.random(90), 1) * 0.03          # rounded: plateaus and ties at every order
        if trial % 4 == 0:
            speeds[:5] = speeds[5]                          # a flat start
        m = from_speeds(speeds)
        env = speed_envelope(m, "fact")
        for order in (1, 2, 4, fact_order(FPS)):
            np.testing.assert_array_equal(motion_beat_frames(m, FPS, order=order),
                                          argrelextrema(env, np.less, order=order)[0])
        smooth = gaussian_filter(speed_envelope(m, "bailando"), BAILANDO_SMOOTH_SIGMA)
        np.testing.assert_array_equal(motion_beat_frames(m, FPS, smooth=True), argrelextrema(smooth, np.less)[0])


def test_reading_a_motions_beats_leaves_scipy_signal_out():
    """scipy.signal (50 MB of scipy in every editor) is not imported to find a motion's beats or score them."""
    import subprocess
    import sys
    code = ("import sys\nimport numpy as np\nimport core.metrics as m\n"
            "p = np.random.default_rng(0).normal(size=(60, 22, 3))\n"
            "m.motion_beats(p); m.bas_fact(p, np.array([0.5, 1.0])); m.bas_bailando(p, np.array([0.5, 1.0]))\n"
            "print('scipy.signal' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "False"
