"""In-betweening/forecasting errors with their baselines, seam velocity, and attention mass on beats."""
from __future__ import annotations

import numpy as np
import pytest
from metric_motions import translating

from core.features.audio import AUDIO_FPS
from core.metrics import (
    MetricError,
    attention_beat_mass,
    attention_on_beat_curve,
    forecast_error,
    inbetween_error,
    linear_interpolation,
    mpjpe,
    seam_velocity,
    zero_velocity,
)

STEP = np.array([0.01, 0.0, 0.02])  # metres per frame


def test_linear_motion_is_reproduced_by_the_interpolation_baseline():
    real = translating(40, STEP)
    keys = [0, 13, 39]
    base = linear_interpolation(real, keys)
    np.testing.assert_allclose(base, real, atol=1e-12)
    assert inbetween_error(base, real, keys) == pytest.approx(0.0, abs=1e-12)


def test_interpolation_holds_the_end_keyframes():
    real = translating(20, STEP)
    base = linear_interpolation(real, [5, 10])
    np.testing.assert_allclose(base[:5], np.repeat(real[5:6], 5, axis=0))
    np.testing.assert_allclose(base[11:], np.repeat(real[10:11], 9, axis=0))


def test_inbetween_error_counts_only_the_free_frames():
    real = translating(30, STEP)
    keys = [0, 29]
    gen = real + [0.03, 0.04, 0.0]  # 5 cm everywhere ...
    gen[keys] += 10.0              # ... and far off on the keyframes, which do not count
    assert inbetween_error(gen, real, keys) == pytest.approx(0.05)
    assert mpjpe(real + [0.0, 0.05, 0.0], real) == pytest.approx(0.05)
    with pytest.raises(MetricError, match="every frame is a keyframe"):
        inbetween_error(real[:2], real[:2], [0, 1])


def test_zero_velocity_baseline_error_grows_linearly():
    real = translating(50, STEP)
    n_seed = 40
    base = zero_velocity(real, n_seed)
    np.testing.assert_array_equal(base[:n_seed], real[:n_seed])
    np.testing.assert_array_equal(base[n_seed:], np.repeat(real[n_seed - 1:n_seed], 10, axis=0))
    speed = np.linalg.norm(STEP)
    curve = forecast_error(base, real, n_seed, per_frame=True)
    np.testing.assert_allclose(curve, speed * np.arange(1, 11))
    assert forecast_error(base, real, n_seed) == pytest.approx(speed * 5.5)


def test_seam_velocity_flags_a_jump_but_not_a_smooth_continuation():
    fps = 30.0
    smooth = translating(60, STEP)
    s = seam_velocity(smooth, 40, fps)
    assert s.seam_speed == pytest.approx(np.linalg.norm(STEP) * fps)
    assert not s.exceeds_p99
    jumped = smooth.copy()
    jumped[40:] += [0.2, 0.0, 0.0]  # a 20 cm pop at the seam
    j = seam_velocity(jumped, 40, fps, reference=smooth)
    assert j.exceeds_p99 and j.seam_speed > j.p99 >= j.p95
    with pytest.raises(MetricError, match="seam frame"):
        seam_velocity(smooth, 0, fps)


BEATS = np.arange(0.5, 6.0, 0.5)  # seconds
N_AUDIO = 200                      # 6.4 s of audio frames


def _near_beat(window):
    t = np.arange(N_AUDIO) / AUDIO_FPS
    return np.array([np.min(np.abs(ti - BEATS)) <= window + 1e-9 for ti in t])


def test_attention_peaked_on_beats_puts_all_its_mass_there():
    frames = np.round(BEATS * AUDIO_FPS).astype(int)
    attn = np.zeros((8, N_AUDIO))
    attn[:, frames] = 1.0 / len(frames)
    r = attention_beat_mass(attn, BEATS, AUDIO_FPS, window_s=0.1)
    assert r.fraction == pytest.approx(1.0)
    assert r.uniform_fraction == pytest.approx(_near_beat(0.1).mean())
    assert r.ratio == pytest.approx(1.0 / r.uniform_fraction) and r.ratio > 1


def test_uniform_attention_matches_the_beat_neighbourhood_share():
    attn = np.full((4, 2, N_AUDIO), 1.0 / N_AUDIO)  # heads x queries x audio frames
    r = attention_beat_mass(attn, BEATS, AUDIO_FPS, window_s=0.1)
    assert r.fraction == pytest.approx(r.uniform_fraction)
    assert r.uniform_fraction == pytest.approx(_near_beat(0.1).mean())
    assert r.ratio == pytest.approx(1.0)


def test_on_beat_curve_peaks_at_zero_offset():
    t = np.arange(N_AUDIO) / AUDIO_FPS
    dist = np.min(np.abs(t[:, None] - BEATS[None, :]), axis=1)
    attn = np.tile(np.exp(-(dist / 0.05) ** 2), (3, 1))
    attn /= attn.sum(axis=1, keepdims=True)
    offsets, curve = attention_on_beat_curve(attn, BEATS, AUDIO_FPS, max_offset_s=0.3)
    assert offsets[len(offsets) // 2] == 0.0 and len(offsets) == 2 * round(0.3 * AUDIO_FPS) + 1
    assert np.nanargmax(curve) == len(offsets) // 2
    flat_offsets, flat = attention_on_beat_curve(np.ones((2, N_AUDIO)), BEATS, AUDIO_FPS)
    np.testing.assert_allclose(flat[np.isfinite(flat)], 1.0)


def test_attention_input_errors():
    with pytest.raises(MetricError, match="non-negative"):
        attention_beat_mass(-np.ones((2, 10)), BEATS)
    with pytest.raises(MetricError, match="no music beats"):
        attention_beat_mass(np.ones((2, 10)), [])
