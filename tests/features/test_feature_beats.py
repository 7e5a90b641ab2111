"""Beats: exact tempo maps from MIDI, librosa tracking against them on real songs, onset envelopes."""
from __future__ import annotations

import mido
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core.features import AudioError, beat_times, load_audio, onset_envelope, tempo_map_beats

SONGS = {"escape_from_chaosland": 135.0, "feelings": 95.0, "metal_madness": 150.0, "war_of_freedom": 140.0}
SR = 16000


def _write_midi(path, tpb, tempo_events, end_tick, tempo_track=0):
    """tempo_events: [(absolute tick, microseconds per beat)] placed on track ``tempo_track`` of two."""
    mid = mido.MidiFile(type=1, ticks_per_beat=tpb)
    tracks = [mido.MidiTrack(), mido.MidiTrack()]
    mid.tracks.extend(tracks)
    last = 0
    for tick, tempo in tempo_events:
        tracks[tempo_track].append(mido.MetaMessage("set_tempo", tempo=tempo, time=tick - last))
        last = tick
    other = tracks[1 - tempo_track]
    other.append(mido.Message("note_on", note=60, velocity=90, time=0))
    other.append(mido.Message("note_off", note=60, velocity=0, time=end_tick))
    mid.save(path)
    return path


def _fmeasure(est, ref, tol):
    """Beat F-measure with one-to-one greedy matching within ``tol`` seconds (as in mir_eval)."""
    used = np.zeros(len(ref), bool)
    hits = 0
    for e in est:
        d = np.where(used, np.inf, np.abs(ref - e))
        j = int(np.argmin(d)) if len(d) else -1
        if j >= 0 and d[j] <= tol:
            used[j] = True
            hits += 1
    p, r = hits / max(len(est), 1), hits / max(len(ref), 1)
    return 2 * p * r / (p + r) if p + r else 0.0


@pytest.mark.parametrize("song,bpm", SONGS.items())
def test_tempo_map_of_each_song(shared_data, song, bpm):
    path = shared_data / "music/sectoid" / song / "notes.mid"
    beats = tempo_map_beats(path)
    assert beats[0] == 0.0
    np.testing.assert_allclose(np.diff(beats), 60.0 / bpm, atol=1e-5)
    assert beats[-1] <= mido.MidiFile(path).length + 1e-6
    # Past the MIDI's end (the audio is longer) the last tempo continues.
    longer = tempo_map_beats(path, duration=beats[-1] + 10.0)
    np.testing.assert_allclose(longer[: len(beats)], beats)
    assert len(longer) == len(beats) + int(10.0 / (60.0 / bpm) + 1e-9)
    if song == "metal_madness":
        tempos = [m for m in mido.MidiFile(path).tracks[0] if m.type == "set_tempo"]
        assert len(tempos) == 3


def test_tempo_changes_and_resolution(tmp_path):
    # 120 BPM for 2 beats, 60 BPM for 2 beats, then 240 BPM; tempo events on the second track; tpb 480.
    path = _write_midi(tmp_path / "changes.mid", 480, [(0, 500000), (960, 1000000), (1920, 250000)], 2880,
                       tempo_track=1)
    np.testing.assert_allclose(tempo_map_beats(path), [0.0, 0.5, 1.0, 2.0, 3.0, 3.25, 3.5])
    # No set_tempo at all: the MIDI default of 120 BPM.
    plain = _write_midi(tmp_path / "plain.mid", 96, [], 96 * 4)
    np.testing.assert_allclose(tempo_map_beats(plain), [0.0, 0.5, 1.0, 1.5, 2.0])
    np.testing.assert_allclose(tempo_map_beats(plain, duration=0.7), [0.0, 0.5])


@settings(max_examples=25, deadline=None)
@given(st.sampled_from([96, 120, 480, 960]),
       st.lists(st.tuples(st.integers(1, 6), st.integers(200000, 1500000)), min_size=1, max_size=5))
def test_tempo_map_property(tmp_path_factory, tpb, segments):
    """Each segment of k beats at tempo T gives k beat intervals of exactly T microseconds."""
    events, tick = [], 0
    for beats, tempo in segments:
        events.append((tick, tempo))
        tick += beats * tpb
    path = _write_midi(tmp_path_factory.mktemp("prop") / "p.mid", tpb, events, tick)
    expected = np.concatenate([np.full(b, t / 1e6) for b, t in segments])
    np.testing.assert_allclose(np.diff(tempo_map_beats(path)), expected, atol=1e-9)


def test_tempo_map_errors(tmp_path):
    with pytest.raises(AudioError, match="tempo map not found"):
        tempo_map_beats(tmp_path / "none.mid")
    (tmp_path / "junk.mid").write_bytes(b"not a midi file at all")
    with pytest.raises(AudioError, match="is not a readable MIDI file"):
        tempo_map_beats(tmp_path / "junk.mid")


def test_beats_land_on_clicks():
    """A 120 BPM click train: beats within a few ms of the clicks (librosa's defaults are 30-45 ms late)."""
    rng = np.random.default_rng(0)
    y = 0.01 * rng.standard_normal(20 * SR).astype(np.float32)
    clicks = np.arange(0.25, 20.0, 0.5)
    decay = np.exp(-np.arange(160) / 40.0).astype(np.float32)
    for t in clicks:
        i = int(t * SR)
        y[i: i + 160] += rng.standard_normal(160).astype(np.float32) * decay
    beats = beat_times(y, SR)
    err = np.array([b - clicks[np.argmin(np.abs(clicks - b))] for b in beats])
    assert len(beats) >= 35
    assert np.median(np.abs(err)) < 0.010
    assert np.median(np.diff(beats)) == pytest.approx(0.5, abs=0.02)


def test_silence_and_tiny_clips_have_no_beats():
    assert beat_times(np.zeros(5 * SR, np.float32)).size == 0
    assert beat_times(np.ones(100, np.float32) * 0.5).size == 0


def test_onset_envelope_for_the_timeline():
    y = np.zeros(4 * SR, np.float32)
    y[2 * SR: 2 * SR + 400] = 0.8
    times, strength = onset_envelope(y, SR)
    assert times.shape == strength.shape and strength.max() == pytest.approx(1.0)
    assert times[np.argmax(strength)] == pytest.approx(2.0, abs=0.05)
    assert np.all(np.diff(times) > 0)
    _, flat = onset_envelope(np.zeros(SR, np.float32), SR)
    assert np.all(flat == 0)


@pytest.mark.parametrize("song,bpm", SONGS.items())
def test_librosa_beats_agree_with_the_tempo_map(shared_data, song, bpm, record_property):
    """On a 20 s excerpt (90-110 s) of each song: the tracked tempo is the song's level, and the tracked beats sit
    on the song's eighth-note grid. librosa can lock onto the off-beats (a half-beat shift) for part of an
    excerpt (metal_madness here), so the on-beat F-measure is measured and reported, not asserted.
    """
    offset = 90.0
    folder = shared_data / "music/sectoid" / song
    clip = load_audio(folder / "mix.ogg", offset=offset, duration=20.0)
    est = beat_times(clip.samples, clip.sr) + offset
    truth = tempo_map_beats(folder / "notes.mid", duration=offset + 21.0)
    period = 60.0 / bpm
    inside = truth[(truth >= offset) & (truth <= offset + 20.0)]
    dist_beat = np.array([np.min(np.abs(truth - b)) for b in est])
    eighths = np.concatenate([truth, truth + period / 2])
    dist_eighth = np.array([np.min(np.abs(eighths - b)) for b in est])
    f_on = _fmeasure(est, inside, 0.07)
    f_any = max(f_on, _fmeasure(est - period / 2, inside, 0.07))
    record_property("beat_agreement", dict(median_ms=float(1000 * np.median(dist_beat)), f70=float(f_on),
                                                 f70_any_phase=float(f_any)))
    print(f"{song}: {len(est)} beats, median to nearest true beat {1000 * np.median(dist_beat):.0f} ms, "
          f"to eighth-note grid {1000 * np.median(dist_eighth):.0f} ms, F(70 ms) {f_on:.2f}, "
          f"F(70 ms, either phase) {f_any:.2f}")
    # the song's level, or its eighths: "feelings" (95 BPM under a steady 190 BPM eighth-note pulse) comes out
    # at 190 on this excerpt (bench/reports/tempo.md: at 96 on its first 120 s, at 2x when slowed)
    ratio = period / np.median(np.diff(est))
    record_property("tempo_ratio", float(ratio))
    assert ratio == pytest.approx(1.0, rel=0.04) or (song == "feelings" and ratio == pytest.approx(2.0, rel=0.04))
    assert np.median(dist_eighth) < 0.070
    assert np.mean(dist_eighth < 0.070) > 0.8
