"""The song's beats follow the prompt's style without Qt: a prompt that names a style puts the tracked beats at
that style's level (found with the song, no audio analysed again), the request's music is retimed to them, and a
tempo correction keeps the beats it was made on whatever the prompt names later (also through the project)."""
from __future__ import annotations

import numpy as np
import pytest

from core.editing.commands import TempoCommand
from core.editing.model import AudioData, CheckpointInfo, EditorModel
from core.editing.tempo import SongTempo, TempoCorrection, halved
from core.editing.undo import UndoStack
from core.io.checkpoint import CheckpointConfig
from core.skeleton import SMPL22

SR = 1000
STYLES = {"waltz": "a waltz", "tango": "a tango"}
CONFIG = CheckpointConfig.from_dict({"conditioning": {"styles": STYLES, "style_tempo": {"all": 108.0, "waltz": 87.0,
                                                                                "tango": 129.0}}})


def checkpoint(has_text: bool = True) -> CheckpointInfo:
    return CheckpointInfo(path=None, skeleton=SMPL22, fps=30.0, card=None, window=240, has_music=True,
                          has_text=has_text, config=CONFIG)


def song(music=None) -> AudioData:
    """Tracked at 140 BPM without a style, at 70 at the waltz's level (the tango's is the song's own)."""
    fast = np.arange(0.2, 20.0, 60.0 / 140.0)
    return AudioData(path="/songs/a.mp3", samples=np.zeros(20 * SR, np.float32), sr=SR, beats=fast, music=music,
                     levels={"waltz": fast[::2].copy()})


def test_style_of_reads_the_prompt_as_the_pipeline_does():
    assert CONFIG.style_of("a slow waltz, spinning") == "waltz"
    assert CONFIG.style_of("waltz") == "waltz" and CONFIG.style_of("tango, a person") == "tango"
    assert CONFIG.style_of("a person spins") is None and CONFIG.style_of(None) is None
    no_tempi = CheckpointConfig.from_dict({"conditioning": {"styles": STYLES}})
    assert no_tempi.style_of("a waltz") is None                                   # no tempo for it: no level
    assert CheckpointConfig.from_dict({}).style_of("a waltz") is None
    assert CONFIG.styles == ("waltz", "tango") and CONFIG.prompt_of(" Waltz ") == "a waltz"
    assert CONFIG.prompt_of("rumba") is None and CONFIG.as_prompt("tango") == "a tango"
    assert CONFIG.as_prompt(" a person spins ") == "a person spins"


def test_a_prompt_naming_a_style_relevels_the_tracked_beats_and_back():
    md = EditorModel()
    md.set_checkpoint(checkpoint())
    md.set_audio(song())
    assert md.beat_style is None and md.tempo.bpm == pytest.approx(140.0)
    heard = []
    md.tempo_changed.connect(lambda: heard.append(md.tempo.bpm))
    md.update_settings(text="a slow waltz")
    assert md.beat_style == "waltz" and heard == [pytest.approx(70.0)]
    np.testing.assert_array_equal(md.beats, md.audio.levels["waltz"])
    assert not md.tempo.corrected                                          # tracked, at the style's level
    md.update_settings(text="a slow waltz, turning")                       # the same style: nothing moves
    assert len(heard) == 1
    md.update_settings(text="", style="tango")                             # the style menu's choice is read too
    assert md.beat_style == "tango" and heard[-1] == pytest.approx(140.0)
    md.update_settings(style="")
    assert md.beat_style is None and len(heard) == 2                       # tango's level is the song's own


def test_a_model_without_text_is_not_relevelled_and_a_style_without_a_level_keeps_the_songs_beats():
    md = EditorModel()
    md.set_checkpoint(checkpoint(has_text=False))
    md.set_audio(song())
    md.update_settings(text="a waltz")
    assert md.beat_style is None and md.tempo.bpm == pytest.approx(140.0)  # the prompt never reaches the model
    audio = song()
    assert audio.beats_at("tango") is audio.beats and audio.beats_at(None) is audio.beats


def test_the_requests_music_is_retimed_to_the_styles_level():
    from core.features.rhythm import BEAT, RHYTHM_DIM, TRACK_FPS
    from core.pipeline import MusicCondition
    track = np.zeros((20 * int(TRACK_FPS), RHYTHM_DIM), np.float32)
    music = MusicCondition(mel=np.zeros((20 * 31, 80), np.float32), beats=song().beats, duration=20.0, track=track)
    md = EditorModel()
    md.set_checkpoint(checkpoint())
    md.set_audio(song(music))
    assert md.music is music
    md.update_settings(text="a waltz")
    assert md.music is not music
    np.testing.assert_array_equal(md.music.beats, md.audio.levels["waltz"])
    # the beat coordinate counts the waltz's beats: one per 60/70 s, not per 60/140
    t = np.arange(track.shape[0]) / TRACK_FPS
    inside = (t > 1.0) & (t < 19.0)
    slope = np.polyfit(t[inside], md.music.track[inside, BEAT], 1)[0]
    assert slope == pytest.approx(70.0 / 60.0, rel=0.02)
    np.testing.assert_array_equal(music.beats, song().beats)                # the song's own condition untouched


def test_a_correction_keeps_the_beats_it_was_made_on_whatever_the_prompt_names_later():
    md, undo = EditorModel(), UndoStack()
    md.set_checkpoint(checkpoint())
    md.set_audio(song())
    md.update_settings(text="a waltz")                                      # 70 BPM shown
    correction = TempoCorrection(md.tempo.bpm, 3, style=md.beat_style)      # what TempoController makes of it
    undo.push(TempoCommand(md, None, correction, "Set the meter to 3/4"))
    kept = np.array(md.beats)
    np.testing.assert_array_equal(kept, md.audio.levels["waltz"])           # the waltz's beats, at 3/4
    heard = []
    md.tempo_changed.connect(lambda: heard.append(1))
    md.update_settings(text="a tango")
    assert md.beat_style == "tango" and not heard                           # nothing moved
    np.testing.assert_array_equal(md.beats, kept)
    assert md.tempo.corrected and md.tempo.label() == f"{correction.bpm:.1f} BPM, 3/4"
    # the project keeps the level the correction was made on
    again = TempoCorrection.from_dict(correction.to_dict())
    assert again == correction and again.style == "waltz"
    assert TempoCorrection.from_dict({"bpm": 96.0}).style is None           # files written before it
    undo.undo()                                                             # back to the tracked beats, at tango
    assert md.tempo_correction is None and md.tempo.bpm == pytest.approx(140.0)
    # halving what is shown, at no style: from the song's own beats
    st = SongTempo(song(), halved(SongTempo(song(), None).tempo))
    assert st.tempo.bpm == pytest.approx(70.0) and st.style is None


def test_a_correction_refuses_a_style_that_is_no_name():
    from core.editing.tempo import TempoError
    with pytest.raises(TempoError):
        TempoCorrection(120.0, 4, style=3)
    with pytest.raises(TempoError):
        TempoCorrection.from_dict({"bpm": 120.0, "style": ""})
