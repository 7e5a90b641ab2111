"""The pair check (core.data.pair_check) on synthetic clicks and motions, and on one real pair."""
from __future__ import annotations

import numpy as np
import pytest

from core.data import pair_check as pc
from core.features.beats import BEAT_HOP, beat_times, onset_envelope

SR = 16000
FPS = 30.0


def click_track(times, duration, sr=SR):
    """Short 1 kHz bursts at ``times`` (s)."""
    y = np.zeros(int(duration * sr), np.float32)
    burst = (np.sin(2 * np.pi * 1000 * np.arange(320) / sr) * np.exp(-np.arange(320) / 80)).astype(np.float32)
    for t in times:
        i = int(round(t * sr))
        if 0 <= i < y.size - burst.size:
            y[i:i + burst.size] += burst
    return y


def motion_stopping_at(stops, duration, fps=FPS, n_joints=22):
    """Positions whose speed is the distance (s) to the nearest stop: the body halts exactly at each stop."""
    t = np.arange(int(round(duration * fps))) / fps
    stops = np.asarray(stops, dtype=np.float64)
    speed = np.min(np.abs(t[:, None] - stops[None, :]), axis=1)
    x = np.cumsum(speed) / fps
    rest = np.random.default_rng(0).normal(0, 0.3, (n_joints, 3))
    p = np.repeat(rest[None], t.size, axis=0)
    p[..., 0] += x[:, None]
    return p


def test_default_tracker_is_the_projects_beat_times():
    y = click_track(np.arange(0.5, 20, 0.5), 20.0)
    assert np.allclose(pc.track_beats(y, SR), beat_times(y, SR))


def test_minima_on_the_clicks_lock_and_beat_the_shifted_baseline():
    beats = np.arange(6, 900, 15) / FPS       # 120 BPM, on the frame grid (a stop between frames ties)
    p = motion_stopping_at(beats, 30.0)
    minima = pc.speed_minima(p, FPS)
    assert np.allclose(minima, beats, atol=0.5 / FPS)
    lock = pc.phase_locking(pc.beat_phases(minima, beats))
    assert lock["R"] > 0.9 and lock["p"] < 1e-10
    assert min(abs(lock["phase"]), abs(1 - lock["phase"])) < 0.1
    bas = pc.bas_against(p, FPS, beats, n_draws=16)
    for name in ("fact", "bailando"):
        assert bas[name]["diff"] > 0.2 and bas[name]["p"] < 0.25, (name, bas[name])


def test_random_minima_do_not_lock():
    rng = np.random.default_rng(3)
    beats = np.arange(0.0, 60, 0.69)
    minima = np.sort(rng.uniform(0, 60, 60))
    lock = pc.phase_locking(pc.beat_phases(minima, beats))
    assert lock["R"] < 0.25 and lock["p"] > 0.05
    thirds = pc.locking_in_parts(minima, beats, 3)
    assert len(thirds) == 3 and sum(t["n"] for t in thirds) <= lock["n"] + 1


def test_rayleigh_p():
    assert pc.rayleigh_p(0.0, 50) == 1.0
    assert pc.rayleigh_p(0.5, 50) < pc.rayleigh_p(0.3, 50) < pc.rayleigh_p(0.1, 50)
    # for large n Zar's formula approaches exp(-n R^2)
    assert pc.rayleigh_p(0.1, 2000) == pytest.approx(np.exp(-2000 * 0.01), rel=0.1)


@pytest.mark.parametrize("lag", [0.43, -0.8, 1.37])
def test_offset_search_recovers_a_known_lag_within_one_mel_frame(lag):
    # irregular clicks, so that only one lag lines them up
    rng = np.random.default_rng(1)
    clicks = np.cumsum(rng.uniform(0.35, 0.8, 80)) + 1.0
    song = click_track(clicks, clicks[-1] + 3.0)
    given, duration = 4.0, 30.0
    true = given + lag                          # motion frame 0 really belongs at this song time
    stops = clicks - true
    p = motion_stopping_at(stops[(stops > -1) & (stops < duration + 1)], duration)
    minima = pc.speed_minima(p, FPS)
    _, env = onset_envelope(song, SR, BEAT_HOP)
    res = pc.best_lag(env.astype(np.float64), SR / BEAT_HOP, given, minima, duration, n_null=10)
    assert abs(res["lag_s"] - lag) <= 1 / 31.25
    assert res["p"] <= 1 / 11 + 1e-9 and res["corr"] > res["null_mean"] + 3 * res["null_sd"]


def test_scale_scan_finds_a_stretched_time_base():
    beats = np.arange(0.0, 90, 0.69)
    minima = (beats[::3][5:-5] + 0.2 - 2.0) / 1.012   # one stop a bar, motion clock 1.2 % fast, offset 2 s
    z = pc.scale_scan(minima, beats, 2.0, 3)
    assert pc.SCALES[int(np.argmax(z))] == pytest.approx(1.012, abs=0.001)


def test_downbeats_pick_the_accented_phase():
    beats = np.arange(0.0, 30, 0.69)
    rate = SR / BEAT_HOP
    strength = np.zeros(int(31 * rate))
    for i, b in enumerate(beats):
        strength[int(round(b * rate))] = 2.0 if i % 3 == 1 else 1.0
    bars, k, per_phase = pc.downbeats(beats, 3, strength, rate)
    assert k == 1 and np.allclose(bars, beats[1::3]) and per_phase[1] > per_phase[0]


def test_the_style_keeps_its_tempo_level():
    # a waltz accompaniment: accented downbeats, two weaker beats, and off-beat eighths that invite 174 BPM
    period = 60 / 87.0
    beats = np.arange(0.5, 40, period)
    y = click_track(beats, 41.0) + 0.6 * click_track(beats + period / 2, 41.0)
    tuned = pc.track_beats(y, SR, "waltz")
    assert 80 < 60 / np.median(np.diff(tuned)) < 95
    with pytest.raises(pc.PairCheckError, match="polka"):
        pc.track_beats(y, SR, "polka")


def test_bad_input_is_named():
    with pytest.raises(pc.PairCheckError, match="outside the song"):
        pc.check_pair(np.zeros((100, 22, 3)), FPS, np.zeros(SR, np.float32), SR, 5.0, "waltz")
    with pytest.raises(pc.PairCheckError, match="too few"):
        pc.alignment_summary(np.zeros((100, 22, 3)), FPS, np.array([0.5]), np.array([0.1, 0.6]))


def test_a_real_waltz(shared_data):
    from core.data.dance_melody import load_dance_melody
    from core.features.audio import load_audio

    folder = shared_data / "dance" / "dance_with_melody" / "DANCE_W_30"
    if not (folder / "audio.mp3").is_file():
        pytest.skip(f"the Dance-with-Melody pair {folder} is not there")
    clip = load_dance_melody(folder)
    song = load_audio(clip.music, max_seconds=None)
    r = pc.check_pair(clip.positions, clip.fps, song.samples, song.sr, clip.meta["music_offset_s"], "waltz",
                      n_draws=4, n_null=4)
    assert 0.5 < r["minima_per_s"] < 2.0
    assert 80 < r["tuned"]["tempo_bpm"] < 95
    # measured (docs/data/dance_pairs.md): this waltz's speed minima lock to the bar, not to the beat
    assert r["bars"]["locking"]["R"] > 0.25 and r["bars"]["locking"]["p"] < 0.05
    assert r["tempo"]["motion_period_beats"] == 3
    assert "_arrays" in r and r["_arrays"]["minima"].size == r["n_minima"]
