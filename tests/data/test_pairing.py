"""Kinematic beats and the beat-synchronous time warp, on synthetic motions whose beats are known."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core.data.kinematic_beats import (
    BAILANDO_STYLE,
    FACT_STYLE,
    BeatError,
    kinematic_beat_frames,
    kinematic_beats,
    mean_joint_speed,
)
from core.data.pairing import PairingError, _beat_alignment_score, alignment_scores, time_warp_to_beats
from core.skeleton import SMPL22

FPS = 30


def rest_pose() -> np.ndarray:
    """SMPL22 rest pose in world space, pelvis 1 m above the floor."""
    rest = np.zeros((SMPL22.n_joints, 3))
    for j, p in enumerate(SMPL22.parents):
        rest[j] = SMPL22.rest_offsets[j] + (rest[p] if p >= 0 else np.array([0.0, 1.0, 0.0]))
    return rest


def bounce(bpm: float, seconds: float, fps: int = FPS) -> np.ndarray:
    """A body gliding along +X whose speed 1 - cos(2 pi t / T) drops to zero once per beat (t = k T).

    Shifted by half a frame so that the backward-difference speed of frame k T is the unique minimum.
    """
    period = 60.0 / bpm
    t = np.arange(int(round(seconds * fps))) / fps + 0.5 / fps
    x = t - period / (2 * np.pi) * np.sin(2 * np.pi * t / period)
    rest = rest_pose()
    pos = np.repeat(rest[None], t.size, axis=0)
    pos[:, :, 0] += x[:, None]
    return pos.astype(np.float32)


def nearest_distance(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return np.abs(a[:, None] - b[None, :]).min(axis=1)


def test_kinematic_beats_find_the_stops_of_a_bounce():
    pos = bounce(100, 6.0)
    for style in (FACT_STYLE, BAILANDO_STYLE, {"smooth_sigma": None, "order": 1}):
        beats = kinematic_beats(pos, FPS, **style)
        expected = np.arange(1, 10) * 0.6
        assert beats.size == expected.size, style
        assert np.abs(beats - expected).max() <= 1.0 / FPS + 1e-9


def test_min_separation_keeps_the_deepest_minimum():
    speed_profile = np.ones(60)
    speed_profile[[20, 23, 40]] = [0.2, 0.1, 0.3]  # 20 and 23 are 0.1 s apart; 23 is the slower
    x = np.concatenate([[0.0], np.cumsum(speed_profile[1:] / FPS)])
    pos = np.zeros((60, 2, 3))
    pos[:, :, 0] = x[:, None]
    raw = kinematic_beat_frames(pos, FPS, smooth_sigma=None)
    assert list(raw) == [20, 23, 40]
    kept = kinematic_beat_frames(pos, FPS, smooth_sigma=None, min_separation=0.2)
    assert list(kept) == [23, 40]


def test_speed_and_bad_input():
    pos = bounce(120, 2.0)
    speed = mean_joint_speed(pos, FPS)
    assert speed.shape == (pos.shape[0],) and speed.min() >= 0
    with pytest.raises(BeatError, match="frames, joints, 3"):
        kinematic_beats(np.zeros((10, 3)), FPS)
    with pytest.raises(BeatError, match="NaN"):
        kinematic_beats(np.full((10, 2, 3), np.nan), FPS)


def test_100_bpm_motion_lands_on_120_bpm_music():
    pos = bounce(100, 9.0)
    music = np.arange(1, 40) * 0.5
    w = time_warp_to_beats(pos, FPS, music)
    assert w.match_fraction >= 0.9
    lo, hi = w.rate_range
    assert 0.75 - 1e-9 <= lo and hi <= 1.33 + 1e-9
    # Matched pairs are exactly 120 BPM apart on the music side and 100 BPM on the motion side.
    assert np.allclose(np.diff(w.pairs[:, 0]), 0.5) and np.allclose(np.diff(w.pairs[:, 1]), 0.6)
    # The warped motion's own kinematic beats fall within one frame of the music beats.
    beats = w.offset + kinematic_beats(w.positions, FPS, smooth_sigma=None)
    inner = beats[(beats > w.pairs[0, 0] - 0.1) & (beats < w.pairs[-1, 0] + 0.1)]
    assert inner.size >= w.n_matched
    assert nearest_distance(inner, music).max() <= 1.0 / FPS + 1e-9
    assert w.positions.shape[1:] == pos.shape[1:] and w.positions.dtype == np.float32


def test_60_to_160_bpm_cannot_match_one_to_one():
    pos = bounce(60, 10.0)
    music = np.arange(1, 80) * 0.375
    # One motion beat per music beat would need rate 2.67: best effort, a single match, rates clamped.
    strict = time_warp_to_beats(pos, FPS, music, max_skip=0)
    assert strict.n_matched <= 1 and strict.match_fraction < 0.5
    lo, hi = strict.rate_range
    assert 0.75 - 1e-9 <= lo and hi <= 1.33 + 1e-9
    # Skipping beats finds the feasible answer: every motion beat on every third music beat (rate 0.889).
    skip = time_warp_to_beats(pos, FPS, music, max_skip=3)
    assert skip.match_fraction >= 0.85
    assert np.allclose(np.diff(skip.pairs[:, 0]), 1.125)
    assert 0.2 < skip.music_match_fraction < 0.4
    assert skip.stats()["n_matched"] == skip.n_matched


def test_no_music_beats_in_reach_plays_at_natural_speed():
    pos = bounce(100, 4.0)
    w = time_warp_to_beats(pos, FPS, music_beats=[100.0, 200.0], offset=0.0)
    assert w.n_matched == 0 and w.match_fraction == 0.0
    assert w.rate_range == (1.0, 1.0)
    assert np.allclose(w.positions, pos, atol=1e-5)


def test_fixed_offset_grid_and_music_end():
    pos = bounce(100, 9.0)
    music = np.arange(1, 40) * 0.5
    w = time_warp_to_beats(pos, FPS, music, offset_range=(3.0, 5.0), offset_grid=1 / 31.25, music_end=8.0)
    assert 3.0 <= w.offset <= 5.0
    assert abs(w.offset * 31.25 - round(w.offset * 31.25)) < 1e-6
    assert w.end <= 8.0 + 1e-9
    with pytest.raises(PairingError, match="rate limits"):
        time_warp_to_beats(pos, FPS, music, min_rate=1.5, max_rate=1.2)
    with pytest.raises(PairingError, match="frames >= 2"):
        time_warp_to_beats(pos[:1], FPS, music)


@settings(max_examples=25, deadline=None)
@given(
    motion_gaps=st.lists(st.floats(0.25, 1.2), min_size=1, max_size=12),
    music_gaps=st.lists(st.floats(0.25, 1.2), min_size=1, max_size=16),
    min_rate=st.floats(0.5, 1.0), max_rate=st.floats(1.0, 2.0), max_skip=st.integers(0, 3),
)
def test_warp_is_monotone_and_within_rate_limits(motion_gaps, music_gaps, min_rate, max_rate, max_skip):
    motion_beats = np.cumsum(motion_gaps)
    music_beats = np.cumsum(music_gaps)
    n = int((motion_beats[-1] + 0.5) * FPS)
    rng = np.random.default_rng(0)
    pos = np.cumsum(rng.normal(size=(n, 3, 3)).astype(np.float32) * 0.01, axis=0)
    w = time_warp_to_beats(pos, FPS, music_beats, motion_beats=motion_beats, min_rate=min_rate,
                           max_rate=max_rate, max_skip=max_skip)
    assert np.all(np.diff(w.music_knots) > 0) and np.all(np.diff(w.motion_knots) > 0)
    assert np.all(w.segment_rates >= min_rate - 1e-6) and np.all(w.segment_rates <= max_rate + 1e-6)
    if w.n_matched > 1:
        assert np.all(np.diff(w.pairs, axis=0) > 0)
    # Warped frames follow the warp: the pose at music time t is the source pose at motion time w(t).
    k = np.arange(w.n_frames)
    u = w.motion_time(w.offset + k / FPS) * FPS
    ref = np.stack([np.interp(u, np.arange(n), pos[:, j, c]) for j in range(3) for c in range(3)], -1)
    assert np.allclose(w.positions.reshape(len(k), 9), ref, atol=1e-4)


def test_bas_helper_and_report():
    beats = np.array([1.0, 2.0, 3.0])
    assert _beat_alignment_score(beats, beats) == pytest.approx(1.0)
    far = _beat_alignment_score(beats, beats + 0.5)
    assert far < 1e-3
    # FACT averages over motion beats, Bailando over music beats: an extra motion beat only hurts FACT.
    assert _beat_alignment_score(beats, np.append(beats, 2.5), average_over="motion") < 1.0
    assert _beat_alignment_score(beats, np.append(beats, 2.5), average_over="music") == pytest.approx(1.0)
    pos = bounce(120, 5.0)
    scores = alignment_scores(pos, FPS, np.arange(1, 10) * 0.5)
    assert scores["bas_fact"] > 0.9 and scores["bas_bailando"] > 0.9
