"""The song's tempo at a dancer's level: no octave folding, the style's level, tempo changes followed."""
from __future__ import annotations

import numpy as np
import pytest

from core.features.beats import BEAT_HOP, _onset_strength, beat_times, beats_by_style, song_tempo, tempo_map_beats
from core.features.tempo import STYLE_TEMPO_PRIOR, estimate_tempo

SR = 16000


def _hits(times, seconds, gain, length=160, rng=None, tone=None):
    """A signal of decaying noise (or tone) bursts at ``times``."""
    rng = rng or np.random.default_rng(0)
    y = np.zeros(int(seconds * SR), np.float32)
    decay = np.exp(-np.arange(length) / (length / 4)).astype(np.float32)
    for t in times:
        i = int(t * SR)
        if i + length > y.size:
            continue
        burst = (np.sin(2 * np.pi * tone * np.arange(length) / SR) if tone else rng.standard_normal(length))
        y[i:i + length] += gain * burst.astype(np.float32) * decay
    return y


def clicks(bpm: float, seconds: float = 30.0) -> np.ndarray:
    """A click train over faint noise: one pulse, no subdivision, so its tempo has one answer."""
    rng = np.random.default_rng(1)
    y = 0.003 * rng.standard_normal(int(seconds * SR)).astype(np.float32)
    return y + _hits(np.arange(0.1, seconds, 60.0 / bpm), seconds, 1.0, 300, rng)


def waltz_bars(bpm: float, seconds: float = 40.0) -> np.ndarray:
    """3/4: a bass note on each bar's one, chords on two and three, quavers on the hi-hat."""
    period = 60.0 / bpm
    beats = np.arange(0.1, seconds, period)
    quavers = np.arange(0.1, seconds, period / 2)
    y = _hits(beats[::3], seconds, 1.0, 2000, tone=80.0)
    y += _hits(np.setdiff1d(beats, beats[::3]), seconds, 0.5, 1200, tone=400.0)
    y += _hits(quavers, seconds, 0.35, 300, np.random.default_rng(2))
    return y


def _bpm(beats) -> float:
    return 60.0 / float(np.median(np.diff(beats)))


@pytest.mark.parametrize("bpm", [50.0, 60.0, 100.0, 170.0, 230.0])
def test_a_click_train_keeps_its_tempo_from_50_to_230_bpm(bpm):
    """librosa's tracker folds into about 100-160 BPM (its prior at 120): 60 BPM came out at 120, 230 at 115."""
    est = song_tempo(clicks(bpm), SR)
    assert est is not None and est.bpm == pytest.approx(bpm, rel=0.04)
    assert est.meter is None


@pytest.mark.parametrize("rate", [0.8, 1.25])
def test_a_waltz_keeps_its_level_when_played_slower_or_faster(rate):
    bpm = 87.0 * rate
    est = song_tempo(waltz_bars(bpm), SR, style="waltz")
    assert est.bpm == pytest.approx(bpm, rel=0.04)
    assert est.meter == 3 and est.label.endswith("3/4")


def test_a_tempo_change_inside_the_song_is_followed():
    """100 BPM for 30 s, then 130 BPM: the beats of each half at that half's tempo (not one tempo for both)."""
    a, b = clicks(100.0, 30.0), clicks(130.0, 30.0)
    beats = beat_times(np.concatenate([a, b]), SR)
    first, second = beats[beats < 28.0], beats[beats > 34.0]
    assert _bpm(first) == pytest.approx(100.0, rel=0.04)
    assert _bpm(second) == pytest.approx(130.0, rel=0.04)


def test_every_styles_beats_come_from_one_analysis_and_equal_each_styles_own():
    """What the editor loads with a song, so that a prompt naming a style re-levels it without a new analysis."""
    y = clicks(140.0, 20.0)
    by = beats_by_style(y, SR)
    assert set(by) == {None, *STYLE_TEMPO_PRIOR}
    for style, beats in by.items():
        np.testing.assert_array_equal(beats, beat_times(y, SR, style=style))
    assert _bpm(by[None]) == pytest.approx(140.0, rel=0.04) and _bpm(by["waltz"]) == pytest.approx(70.0, rel=0.04)
    assert all(b.size == 0 for b in beats_by_style(np.zeros(5 * SR, np.float32), SR).values())


def test_a_second_style_of_one_clip_reuses_its_audio_analysis(monkeypatch):
    """A song conditioned without a style and then for prompts that name one (issue 31): the clip's onset envelope
    and tempo salience are made once; each distinct level is tracked once; the beats are each style's own."""
    from core.features import beats as beats_mod
    from core.features import tempo as tempo_mod
    from core.features.audio import AudioClip
    from core.pipeline import Pipeline

    calls = {"envelope": 0, "salience": 0, "tracking": 0}

    def counted(name, fn):
        def wrapper(*a, **k):
            calls[name] += 1
            return fn(*a, **k)
        return wrapper

    monkeypatch.setattr(beats_mod, "_onset_strength", counted("envelope", beats_mod._onset_strength))
    monkeypatch.setattr(tempo_mod, "tempo_salience", counted("salience", tempo_mod.tempo_salience))
    monkeypatch.setattr(tempo_mod, "track_beats", counted("tracking", tempo_mod.track_beats))
    y = clicks(140.0, 20.0)
    clip = AudioClip(y, SR)                   # no path, so no tempo map beside it: the tracker finds the beats
    styles = (None, "waltz", "cha-cha", "waltz", None)
    found = [Pipeline.music_condition(None, clip, style=s).beats for s in styles]
    assert calls == {"envelope": 1, "salience": 1, "tracking": 2}      # 140 BPM, and 70 for the waltz
    found[1] -= 1.0                           # a condition's beats are its own: shifting them moves no other
    for s, beats in zip(styles[2:], found[2:], strict=True):
        np.testing.assert_array_equal(beats, beat_times(y, SR, style=s))
    assert _bpm(found[0]) == pytest.approx(140.0, rel=0.04) and _bpm(found[3]) == pytest.approx(70.0, rel=0.04)
    again = Pipeline.music_condition(None, clip, style="waltz").beats
    np.testing.assert_array_equal(again, beat_times(y, SR, style="waltz"))


def test_silence_noise_and_nan_have_no_tempo():
    assert song_tempo(np.zeros(10 * SR, np.float32), SR) is None
    assert song_tempo(np.full(10 * SR, np.nan, np.float32), SR) is None
    assert estimate_tempo(np.zeros(500), SR / BEAT_HOP) is None


@pytest.mark.parametrize("rate,true", [(0.7, 98.0), (1.4, 196.0)])
def test_a_real_song_stretched_keeps_its_tempo_level(shared_data, rate, true):
    """war_of_freedom (140 BPM, its notes.mid) played 0.7x and 1.4x as fast: librosa's defaults gave 125 and
    129 (bench/reports/tempo.md)."""
    import librosa

    from core.features import load_audio
    folder = shared_data / "music/sectoid/war_of_freedom"
    clip = load_audio(folder / "mix.ogg", offset=20.0, duration=40.0)
    assert _bpm(tempo_map_beats(folder / "notes.mid", duration=60.0)) == pytest.approx(140.0, rel=1e-3)
    y = librosa.effects.time_stretch(clip.samples, rate=rate)
    est = estimate_tempo(_onset_strength(y, SR, BEAT_HOP), SR / BEAT_HOP)
    assert est.bpm == pytest.approx(true, rel=0.04)


def test_a_slowed_waltz_without_a_style_is_read_at_its_crotchets_by_its_bar(shared_data):
    """DANCE_W_15 (83 BPM) played 0.8x: its crotchet stands less far above its octave's floor than the duple walk
    asks (LEVEL_PROMINENCE), and without a style it was read at its quavers (134 BPM); its bar, an accent every
    three beats, brings it to its crotchet, the level the waltz's style gives."""
    import librosa

    from core.features import load_audio
    clip = load_audio(shared_data / "dance/dance_with_melody/DANCE_W_15/audio.mp3", offset=20.0, duration=40.0)
    env = _onset_strength(librosa.effects.time_stretch(clip.samples, rate=0.8), SR, BEAT_HOP)
    styled = estimate_tempo(env, SR / BEAT_HOP, style="waltz")
    assert styled.bpm == pytest.approx(83.3 * 0.8, rel=0.04)
    assert estimate_tempo(env, SR / BEAT_HOP).bpm == pytest.approx(styled.bpm, rel=0.04)
