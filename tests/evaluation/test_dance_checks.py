"""The dance checks' measurements: step rate, the style classifier, root jitter, the tempo-stretched song."""
from __future__ import annotations

import numpy as np
import pytest

from core.evaluation.dance import root_jitter_cm, stretched_music
from core.evaluation.style import StyleClassifier, StyleError, step_rate, style_features, windows


def _stepping(rate_hz: float, n: int = 300, seed: int = 0, sway: float = 0.0) -> np.ndarray:
    """A body whose joints all move with a speed that dips ``rate_hz`` times a second."""
    from core.data.retarget import REST
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 30.0
    phase = 2 * np.pi * rate_hz * t
    # position advances by (phase - sin(phase)) / (2 pi): its speed 1 - cos(phase) is zero once a period
    x = 0.3 * (phase - np.sin(phase)) / (2 * np.pi)
    p = np.tile(REST, (n, 1, 1)) + np.array([0.0, 0.95, 0.0])
    p[:, :, 2] += x[:, None]
    p[:, :, 0] += sway * np.sin(2 * np.pi * 0.4 * t)[:, None]
    return p + rng.normal(scale=1e-4, size=p.shape)


def test_step_rate_counts_the_speed_minima_per_second():
    assert step_rate(_stepping(1.0)) == pytest.approx(1.0, abs=0.15)
    assert step_rate(_stepping(2.0)) == pytest.approx(2.0, abs=0.15)
    with pytest.raises(StyleError, match="at least 5 frames"):
        step_rate(np.zeros((3, 22, 3)))


def test_the_classifier_separates_two_kinds_of_motion():
    slow = [_stepping(1.0, seed=i, sway=0.2) for i in range(6)]
    fast = [_stepping(1.7, seed=10 + i) for i in range(6)]
    clf = StyleClassifier.fit(slow[:4] + fast[:4], ["waltz"] * 4 + ["cha-cha"] * 4)
    assert clf.predict(slow[4:] + fast[4:]) == ["waltz", "waltz", "cha-cha", "cha-cha"]
    prob = clf.probabilities(slow[4:])
    assert prob.shape == (2, 2) and np.allclose(prob.sum(axis=1), 1.0)
    with pytest.raises(StyleError, match="at least two styles"):
        StyleClassifier.fit(slow, ["waltz"] * 6)
    with pytest.raises(StyleError, match="SMPL-22"):
        style_features(np.zeros((30, 24, 3)))


def test_windows_cover_the_clip_to_its_end():
    p = np.zeros((100, 22, 3))
    ws = windows(p, 40, 30)
    assert [len(w) for w in ws] == [40] * 3 and windows(p, 200, 10) == []
    p[-1] = 1.0
    assert (windows(p, 40, 25)[-1][-1] == 1.0).all()          # starts 0, 25, 50 and one ending at the end


def test_root_jitter_is_the_mean_second_difference():
    p = np.zeros((5, 22, 3))
    p[:, 0, 0] = [0.0, 0.01, 0.0, 0.01, 0.0]           # +-1 cm zig-zag: second differences of 2 cm
    assert root_jitter_cm(p) == pytest.approx(2.0)
    p[:, 0, 0] = np.arange(5) * 0.05                     # constant speed: no jitter
    assert root_jitter_cm(p) == pytest.approx(0.0, abs=1e-9)


def test_stretched_song_covers_the_window(tmp_path):
    import soundfile as sf
    sr = 16000
    t = np.arange(int(20 * sr)) / sr
    clicks = (np.sin(2 * np.pi * 440 * t) * (np.mod(t, 0.5) < 0.05)).astype(np.float32)
    path = tmp_path / "clicks.wav"
    sf.write(path, clicks, sr)
    for f in (0.8, 1.25):
        music = stretched_music(str(path), 1.0, 300, f)
        mel = music.window(0.0, 300, 30.0)
        assert mel.shape == (313, 80)
        # its beats are tracked again: every 0.5 / f s, from the whole stretched song (as the app tracks a song it
        # opens) or from 30 s of song around the window, on the window's clock either way
        assert np.median(np.diff(music.beats)) == pytest.approx(0.5 / f, rel=0.05)
        around = stretched_music(str(path), 1.0, 300, f, whole_song=False)
        assert np.median(np.diff(around.beats)) == pytest.approx(0.5 / f, rel=0.05)
        assert music.beats[0] < 0.5 / f + 0.05 and music.beats[-1] > 10.0 - 0.5 / f - 0.05
        np.testing.assert_allclose(music.beats[:5], around.beats[:5], atol=0.03)
        # onsets every 0.5 s of song time come every 0.5 / f s after the stretch
        energy = mel.mean(axis=1)
        onsets = np.flatnonzero((energy[1:] > energy.mean()) & (energy[:-1] <= energy.mean()))
        assert np.median(np.diff(onsets)) / 31.25 == pytest.approx(0.5 / f, rel=0.1)


def test_held_out_motion_is_what_no_model_trains_on(shared_data):
    """The in-betweening rows on other motion read only the in-betweener's held-out clips: CMU 01's last part
    (its first part is training data) and the salsa's dance 05, none of its crops overlapping another."""
    from core.data.motion_corpus import CMU01_HOLDOUT_SHARE, _source_files, load_source_clip
    from core.evaluation.dance import held_out_motion, oos_clips
    take = load_source_clip("cmu_01", _source_files(shared_data)["cmu_01"][0], 30.0).positions
    cut = int(round(take.shape[0] * (1.0 - CMU01_HOLDOUT_SHARE)))
    crops = oos_clips(shared_data)
    assert crops and all(c.shape == (240, 22, 3) for c in crops)
    for c in crops:                       # each crop is a stretch of the held-out part, none of the trained part
        starts = [s for s in range(take.shape[0] - 239) if np.allclose(take[s], c[0])]
        assert starts and min(starts) >= cut, (starts, cut)
    salsa = held_out_motion("cmu_salsa", shared_data, max_items=100)
    held = [load_source_clip("cmu_salsa", p, 30.0).positions for p in _source_files(shared_data)["cmu_salsa"]
            if p.stem.startswith(("60_05", "61_05"))]
    assert len(held) == 2 and len(salsa) == sum(h.shape[0] // 240 for h in held)
    firsts = [c[0] for c in salsa]
    assert all(any(np.allclose(f, h[s]) for h in held for s in range(0, h.shape[0], 240)) for f in firsts)


def test_the_feet_anchor_skates_more_played_faster_and_lists_only_the_songs_there(tmp_path):
    """The rule outside ballroom is read at each song's lock rate because skating rises with the playback rate for
    real motion too: a foot on the floor gliding at 0.4 m/s (under the metric's 0.5) skates once played 1.6x."""
    from types import SimpleNamespace

    from core.data.retarget import REST
    from core.evaluation.feet import ANCHOR_RATES, LOOPS, outside_ballroom_songs, real_skating_at_rates
    from core.skeleton import SMPL22
    n = 900
    p = np.tile(REST, (n, 1, 1)).astype(np.float64)
    p[:, :, 1] -= p[0, :, 1].min()                                   # the feet on the floor
    p[:, :, 2] += 0.4 * np.arange(n)[:, None] / 30.0                 # the whole body gliding at 0.4 m/s
    anchor = real_skating_at_rates([SimpleNamespace(source=p, start_frame=0)], SMPL22, 30.0)
    assert list(anchor) == list(ANCHOR_RATES)
    assert anchor[1.0] == 0.0 and anchor[1.6] > 0.9                  # 0.64 m/s at 1.6x: every transition skates
    assert all(a <= b for a, b in zip(anchor.values(), list(anchor.values())[1:], strict=False))
    (tmp_path / "music" / "sectoid" / "a_song").mkdir(parents=True)
    (tmp_path / "music" / "sectoid" / "a_song" / "mix.ogg").write_bytes(b"")
    (tmp_path / "music" / "sectoid" / "no_mix").mkdir()
    (tmp_path / "music" / "loops_cc0").mkdir()
    (tmp_path / "music" / "loops_cc0" / LOOPS[0]).write_bytes(b"")
    assert list(outside_ballroom_songs(tmp_path)) == ["a_song", LOOPS[0]]
    assert outside_ballroom_songs(tmp_path / "elsewhere") == {}
