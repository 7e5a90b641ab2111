"""The song's tempo, shown and corrected, without Qt: a correction is an undoable edit of the editor's model, its
beats are what every user of the beats reads, the tempo lock's music is retimed to it, and the project file
keeps it (files written before it existed still open)."""
from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest

from core import project as project_io
from core.editing.commands import TempoCommand
from core.editing.model import AudioData, EditorModel
from core.editing.song import SongStatus, music_gap_note
from core.editing.tempo import (
    TapTempo,
    Tempo,
    TempoCorrection,
    TempoError,
    corrected_beats,
    doubled,
    halved,
    retimed_music,
    tempo_of,
)
from core.editing.undo import UndoStack
from core.skeleton import SMPL22

SR = 1000


def song(bpm=140.0, seconds=20.0, start=0.2, jitter=0.004, music=None) -> AudioData:
    """A song whose tracker found beats at ``bpm`` (a little jitter, as a tracker's)."""
    b = np.arange(start, seconds, 60.0 / bpm)
    b = b + np.random.default_rng(1).normal(0.0, jitter, b.size)
    return AudioData(path="/songs/a.mp3", samples=np.zeros(int(seconds * SR), np.float32), sr=SR, beats=b,
                     music=music)


def test_the_tempo_shown_is_the_tracked_beats_in_bpm_and_a_song_without_beats_has_none():
    md = EditorModel()
    assert md.tempo is None and md.beats.size == 0
    md.set_audio(song(140.0))
    assert md.tempo.bpm == pytest.approx(140.0, rel=0.01) and not md.tempo.corrected
    assert md.tempo.label().endswith("BPM, 4/4") and md.tempo.label().startswith("14")
    md.set_audio(AudioData(path=None, samples=np.zeros(SR, np.float32), sr=SR, beats=np.zeros(0)))
    assert md.tempo.bpm is None and md.tempo.label() == "no beat found"


def test_halving_is_an_undoable_edit_whose_beats_are_every_other_tracked_beat_from_the_downbeat():
    md, undo = EditorModel(), UndoStack()
    md.set_audio(song(140.0))
    tracked = np.array(md.beats)
    heard = []
    md.tempo_changed.connect(lambda: heard.append(md.tempo.bpm))
    undo.push(TempoCommand(md, None, halved(md.tempo), "Halve the tempo"))
    assert md.tempo.bpm == pytest.approx(70.0, rel=0.01) and md.tempo.corrected
    np.testing.assert_array_equal(md.beats, tracked[md.tracked_tempo.downbeat % 2::2])
    assert not md.beats.flags.writeable
    undo.undo()
    assert md.tempo_correction is None and not md.tempo.corrected
    np.testing.assert_array_equal(md.beats, tracked)
    undo.redo()
    assert md.tempo.bpm == pytest.approx(70.0, rel=0.01)
    assert len(heard) == 3


def test_doubling_splits_every_tracked_interval_and_reaches_the_ends_of_the_song():
    tracked = song(70.0, seconds=10.0, start=0.6).beats
    b = corrected_beats(tracked, 140.0, 10.0)
    mids = 0.5 * (tracked[:-1] + tracked[1:])
    for t in np.concatenate([tracked, mids]):       # the tracked beats and the middle of each interval
        assert np.min(np.abs(b - t)) < 1e-9
    assert b.size == 2 * tracked.size - 1 + np.sum(b < tracked[0]) + np.sum(b > tracked[-1])
    assert b[0] >= 0 and b[0] < 60.0 / 140.0 and b[-1] <= 10.0 and 10.0 - b[-1] < 60.0 / 140.0
    assert tempo_of(b) == pytest.approx(140.0, rel=0.02)


def test_a_typed_tempo_far_from_the_tracked_one_is_a_grid_on_the_tracked_beats_phase():
    tracked = song(120.0, seconds=30.0, start=0.31, jitter=0.0).beats
    b = corrected_beats(tracked, 80.0, 30.0)          # 2/3 of the tracked tempo: no simple ratio
    np.testing.assert_allclose(np.diff(b), 0.75)
    assert b[0] == pytest.approx(0.31 % 0.75, abs=1e-6)   # every second grid beat falls on a tracked one...
    assert np.min(np.abs(tracked[:, None] - b[None, :]), axis=1).max() < 0.26   # ...and none far from them
    silent = corrected_beats([], 100.0, 3.0)           # a song without beats: the grid from 0
    np.testing.assert_allclose(silent, [0.0, 0.6, 1.2, 1.8, 2.4, 3.0])


def test_tapping_gives_the_mean_interval_of_the_recent_taps_and_a_pause_starts_again():
    tap = TapTempo()
    assert tap.tap(10.0) is None
    assert tap.tap(10.5) == pytest.approx(120.0)
    assert tap.tap(11.0) == pytest.approx(120.0)
    assert tap.tap(11.6) == pytest.approx(60.0 / (1.6 / 3))
    assert tap.tap(20.0) is None                    # after a pause: a new run
    assert tap.tap(20.4) == pytest.approx(150.0)


def test_a_correction_refuses_what_is_no_tempo():
    for bad in (0, -5, float("nan"), 1e6, "fast", True):
        with pytest.raises(TempoError):
            TempoCorrection(bad)
    with pytest.raises(TempoError):
        TempoCorrection(120.0, 7)
    with pytest.raises(TempoError):
        TempoCorrection.from_dict({"tempo": 120})
    assert TempoCorrection.from_dict(TempoCorrection(96.5, 3).to_dict()) == TempoCorrection(96.5, 3)
    assert halved(Tempo(30.0)).bpm == 20.0 and doubled(Tempo(300.0)).bpm == 400.0     # clamped, not refused


class _Music:
    """What ``retimed_music`` and the model read of a ``core.pipeline.MusicCondition``."""

    def __init__(self, beats, seconds):
        from dataclasses import make_dataclass

        from core.features.audio import AUDIO_FPS, N_MELS
        from core.features.rhythm import TRACK_DIM, TRACK_FPS
        cls = make_dataclass("M", ["mel", "beats", "duration", "track", "clip"])
        rng = np.random.default_rng(0)
        track = rng.normal(size=(int(seconds * TRACK_FPS) + 1, TRACK_DIM)).astype(np.float32)
        self.value = cls(rng.normal(size=(int(seconds * AUDIO_FPS), N_MELS)).astype(np.float32), beats,
                         seconds, track, object())


def test_the_music_a_request_is_made_with_carries_the_corrected_beats_and_the_songs_other_rhythm():
    from core.features.rhythm import BAR, BEAT, CHROMA, TRACK_FPS, beat_coordinate
    audio = song(140.0)
    music = _Music(audio.beats, 20.0).value
    audio.music = music
    md = EditorModel()
    md.set_audio(audio)
    assert md.music is music                         # uncorrected: the song's own condition
    md.set_tempo_correction(TempoCorrection(70.0, 3))
    retimed = md.music
    np.testing.assert_array_equal(retimed.beats, md.beats)
    t = np.arange(music.track.shape[0]) / TRACK_FPS
    np.testing.assert_allclose(retimed.track[:, BEAT], beat_coordinate(t, md.beats), rtol=1e-6)
    bar_slope = np.median(np.diff(retimed.track[:, BAR]) / np.diff(retimed.track[:, BEAT]))
    assert bar_slope == pytest.approx(1 / 3)         # three beats a bar, as corrected
    np.testing.assert_array_equal(retimed.track[:, CHROMA], music.track[:, CHROMA])
    assert retimed.clip is None and music.beats is audio.beats     # the song's own condition is untouched
    assert retimed_music(None, md.beats) is None


def test_the_correction_is_saved_in_the_project_and_an_older_file_opens_without_one(tmp_path):
    m = np.zeros((10, SMPL22.n_joints, 3), np.float32)
    p = project_io.Project(motion=m, fps=30.0, skeleton=SMPL22, tempo=TempoCorrection(67.5, 3).to_dict())
    path = project_io.save_project(p, tmp_path / "p.mofusion")
    assert TempoCorrection.from_dict(project_io.load_project(path).tempo) == TempoCorrection(67.5, 3)
    old = project_io.save_project(project_io.Project(motion=m, fps=30.0, skeleton=SMPL22), tmp_path / "old.mofusion")
    with zipfile.ZipFile(old) as z:
        assert "tempo" not in json.loads(z.read("project.json"))    # as every file written before it existed
    assert project_io.load_project(old).tempo is None
    bad = project_io.Project(motion=m, fps=30.0, skeleton=SMPL22, tempo={"bpm": -3})
    with pytest.raises(project_io.ProjectError, match="tempo"):
        project_io.save_project(bad, tmp_path / "bad.mofusion")


def test_the_song_field_says_what_is_loading_and_generate_what_it_waits_for():
    md = EditorModel()
    assert md.song_status.label() == "no song" and md.song_status.waiting_for() == ""
    md.set_song_status(SongStatus("loading", "a.mp3", "beats"))
    assert md.song_status.label() == "a.mp3 (loading: finding the beats…)"
    assert md.song_status.waiting_for() == "the song's beats"
    md.set_audio(song())
    assert md.song_status.state == "ready" and md.song_status.label() == "a.mp3"
    with pytest.raises(ValueError):
        SongStatus("half-done")


def test_a_dance_longer_than_its_song_is_told_how_much_of_it_has_no_music():
    assert music_gap_note(8.0, 0.5, 30.0) == "7.5 s of the dance has no music"
    assert music_gap_note(8.0, 8.01, 30.0) == "" and music_gap_note(8.02, 8.0, 30.0) == ""
    assert music_gap_note(8.0, None, 30.0) == ""


def test_corrected_beats_reach_the_music_condition_as_given():
    from core.pipeline import MusicCondition
    music = MusicCondition(mel=np.zeros((100, 80), np.float32), beats=np.arange(0.0, 3.0, 0.5), duration=3.0)
    retimed = retimed_music(music, [0.0, 1.0, 2.0], 4)
    np.testing.assert_array_equal(retimed.beats, [0.0, 1.0, 2.0])
    np.testing.assert_array_equal(music.beats, np.arange(0.0, 3.0, 0.5))       # the original is left as it was
