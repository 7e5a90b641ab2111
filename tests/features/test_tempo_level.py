"""The level without a style follows the song's rate: no octave flip between neighbouring rates."""
from __future__ import annotations

import numpy as np
import pytest
from test_song_tempo import _hits

from core.features.beats import BEAT_HOP, _onset_strength, song_tempo, tempo_map_beats
from core.features.tempo import estimate_tempo

SR = 16000
RATES = (0.6, 0.8, 1.0, 1.2, 1.5)


def drum_loop(bpm: float, seconds: float = 20.0) -> np.ndarray:
    """Hi-hat eighths over a kick on every beat, over faint noise: its strongest pulse is the eighths."""
    rng = np.random.default_rng(0)
    period = 60.0 / bpm
    y = 0.02 * rng.standard_normal(int(seconds * SR)).astype(np.float32)
    y += _hits(np.arange(0.1, seconds, period / 2), seconds, 1.0, 300, rng)
    y += _hits(np.arange(0.1 + period / 4, seconds, period / 2), seconds, 0.5, 200, rng)
    y += _hits(np.arange(0.1, seconds, period), seconds, 0.5, 1600, rng, tone=60.0)
    return y


def test_the_level_keeps_its_octave_from_0_6x_to_1_5x():
    """The same pattern at 57-143 BPM: found / played tempo is one value for every rate (the rule before read
    the 1.5x version at its half, a jump of two octaves for a dancer between 1.2x and 1.5x)."""
    ratio = [song_tempo(drum_loop(95.0 * r), SR).bpm / (95.0 * r) for r in RATES]
    octaves = np.round(np.log2(ratio))
    assert np.all(octaves == octaves[0]), ratio
    assert np.allclose(ratio, ratio[0], rtol=0.06), ratio


@pytest.mark.parametrize("rate", [0.7, 1.3])
def test_a_slow_song_is_read_at_its_crotchet_slowed_or_sped_up(shared_data, rate):
    """feelings (95 BPM by its notes.mid): its eighths and sixteenths outweigh its crotchet, which stood 1.3-1.9
    times above its floor slowed 0.6-0.9x, where a 140 BPM song's half note at 1.5x stands 2.1: without the band
    of strong pulses above it, 0.7x was read at its eighths (134 BPM) and 1.3x at its crotchet."""
    import librosa

    from core.features import load_audio
    folder = shared_data / "music/sectoid/feelings"
    clip = load_audio(folder / "mix.ogg", offset=20.0, duration=40.0)
    beats = tempo_map_beats(folder / "notes.mid", duration=60.0)
    true = 60.0 / float(np.median(np.diff(beats))) * rate
    env = _onset_strength(librosa.effects.time_stretch(clip.samples, rate=rate), SR, BEAT_HOP)
    assert estimate_tempo(env, SR / BEAT_HOP).bpm == pytest.approx(true, rel=0.04)


@pytest.mark.parametrize("bpm", [96.0, 120.0, 150.0])
def test_a_metronome_is_read_at_its_clicks(bpm):
    """Clean clicks, no accent: every lag of a click train's autocorrelation is a peak, so its half and third
    look like slower levels; only the music's accents make a slower pulse the beat (a 120 BPM metronome was read
    at 60, a 150 one at 50)."""
    t = np.arange(int(20 * SR)) / SR
    clicks = (np.sin(2 * np.pi * 440 * t) * (np.mod(t, 60.0 / bpm) < 0.05)).astype(np.float32)
    assert song_tempo(clicks, SR).bpm == pytest.approx(bpm, rel=0.04)


def _salience_with_peaks(peaks: dict[float, float]):
    """A whitened salience (1 = no peak) with narrow peaks {BPM: height}, accented alike on the long window."""
    from core.features.tempo import GRID_BPM, Salience
    grid = np.geomspace(GRID_BPM[0], GRID_BPM[1], 961)
    values = np.ones_like(grid)
    for bpm, height in peaks.items():
        values += (height - 1.0) * np.exp(-0.5 * (np.log2(grid / bpm) / 0.005) ** 2)
    empty = np.zeros((0, 0))
    return Salience(grid=grid, values=values, meter=values.copy(), local_grid=grid[:0], local=empty,
                    local_times=np.zeros(0))


def test_a_slower_pulse_a_little_off_the_exact_half_is_read_at_its_own_peak():
    """Eighths at 187.5 BPM, the crotchet's peak at 91.3 (2.6 % under the exact half, as a cha-cha slowed 0.8x
    had it) nearly as strong, the minim at 45.7: the crotchet is in the band of strong pulses, so the beat is the
    minim, as at the song's other rates. Read at the exact half (93.75, +-2 %) it fell out of the band and the
    level was the crotchet at this one rate."""
    from core.features.tempo import choose_level
    sal = _salience_with_peaks({187.5: 4.6, 91.3: 4.1, 45.7: 1.7})
    assert choose_level(sal) == pytest.approx(45.7, rel=0.01)
    # the same hierarchy at the exact halves gives the same level: the rule does not hang on the peaks' spacing
    assert choose_level(_salience_with_peaks({187.5: 4.6, 93.75: 4.1, 46.9: 1.7})) == pytest.approx(46.9, rel=0.01)
    # and a crotchet well under the band's share is the beat
    assert choose_level(_salience_with_peaks({187.5: 4.6, 93.75: 2.0, 46.9: 1.7})) == pytest.approx(93.75, rel=0.01)
