"""The song's tempo shown and corrected in the window, and a song on screen while it loads: the real MainWindow
under Xvfb with the tiny random-init checkpoint."""
from __future__ import annotations

import threading

import numpy as np
import pytest
import soundfile as sf
from gui_helpers import write_clicks

pytest.importorskip("pytestqt")
import test_app  # noqa: E402
from test_app import WAIT_MS, load_song  # noqa: E402

from core.editing.song import NO_BEAT, NO_BEAT_UNLOCKED  # noqa: E402

pytestmark = pytest.mark.gui
window = test_app.window         # the editor window on the tiny model, as the window tests have it


def grid(w) -> np.ndarray:
    """The beat lines the timeline draws (one pair of points per beat)."""
    x, _ = w.timeline._music_beats.getData()
    return np.asarray(x if x is not None else [])[::2]


def test_the_controls_show_the_tempo_and_halving_it_moves_every_use_of_the_beats(qtbot, window, tmp_path):
    w = window
    load_song(qtbot, w, write_clicks(tmp_path / "clicks.wav", 8.0))
    md, t = w.model, w.controls.tempo
    assert md.tempo.bpm == pytest.approx(120.0, rel=0.02)
    assert t.label.text() == f"{md.tempo.label()} (tracked)" and " BPM, " in t.label.text()
    assert not t.reset.isEnabled()
    tracked = np.array(md.beats)
    np.testing.assert_allclose(grid(w), tracked)
    t.halve.click()
    assert md.tempo.bpm == pytest.approx(60.0, rel=0.02) and t.label.text().endswith("(corrected)")
    halved = np.array(md.beats)
    assert len(halved) == pytest.approx(len(tracked) / 2, abs=1)
    np.testing.assert_allclose(grid(w), halved)                       # the beat grid
    a, b = w.display.bar_at(3.1)                                      # a bar of the song's meter at 60 BPM
    assert a <= 3.1 < b and b - a == pytest.approx(md.tempo.beats_per_bar * 1.0, abs=0.1)
    job = w.generation.job(60, "generate", "Generate")
    np.testing.assert_allclose(job.music.beats, halved)               # the tempo lock's beats
    assert job.music is not md.audio.music
    md.update_settings(snap_to_beats=True)
    assert md.settings.snap_to_beats
    with qtbot.waitSignal(w.generation_applied, timeout=WAIT_MS):
        w.generation.generate()
    w.controls.live_resample.setChecked(False)
    on = np.round(halved * md.fps).astype(int)
    off = [f for f in np.round(tracked * md.fps).astype(int) if f not in on and 2 <= f < md.n_frames - 2]
    w.display.seek((off[0] + 2) / md.fps)     # next to a tracked beat that the halved tempo dropped
    w.editing.pin_keyframe()
    key = md.pins.keyframes[-1]
    assert key in on and abs(key - off[0] - 2) == np.min(np.abs(on - off[0] - 2))   # on a corrected beat
    assert w.undo_stack.undo_text.startswith("Pin")
    w.undo_stack.undo()                                               # the pin
    w.undo_stack.undo()                                               # the dance
    assert w.undo_stack.undo_text == "Halve the tempo"
    w.undo_stack.undo()
    assert md.tempo_correction is None and t.label.text().endswith("(tracked)")
    np.testing.assert_allclose(grid(w), tracked)


def test_a_corrected_tempo_is_saved_in_the_project_and_comes_back(qtbot, window, tmp_path):
    w = window
    load_song(qtbot, w, write_clicks(tmp_path / "clicks.wav", 6.0))
    with qtbot.waitSignal(w.generation_applied, timeout=WAIT_MS):
        w.generation.generate()
    t = w.controls.tempo
    t.bpm.setValue(96.0)                      # typed (the spin box emits on Enter or when it loses focus)
    t.meter.setCurrentIndex(t.meter.findText("3/4"))
    assert w.model.tempo.label() == "96.0 BPM, 3/4"
    path = tmp_path / "dance.mofusion"
    assert w.projects.save_project_to(path)
    w.tempo.reset()
    assert w.model.tempo_correction is None
    with w.waiter.event(w.model.audio_changed, timeout=WAIT_MS):
        assert w.projects.open_project(path)
    assert w.model.tempo.corrected and w.model.tempo.label() == "96.0 BPM, 3/4"
    assert t.label.text() == "96.0 BPM, 3/4 (corrected)" and t.meter.currentText() == "3/4"
    np.testing.assert_allclose(np.diff(w.model.beats), 0.625, atol=1e-6)     # 96 BPM: a grid


def test_tapping_sets_the_tempo_and_a_run_of_taps_is_one_undo_step(qtbot, window, tmp_path):
    w = window
    load_song(qtbot, w, write_clicks(tmp_path / "clicks.wav", 6.0))
    clock = iter([100.0, 100.4, 100.8, 101.2, 101.6])
    w.tempo.clock = lambda: next(clock)
    steps = w.undo_stack.count()
    for _ in range(5):
        w.act_tap_tempo.trigger()             # the T key's action
    assert w.model.tempo.bpm == pytest.approx(150.0)
    assert w.undo_stack.count() == steps + 1 and w.undo_stack.undo_text == "Tap the tempo"
    w.undo_stack.undo()
    assert w.model.tempo_correction is None


def test_the_song_says_it_is_loading_shows_its_waveform_and_generate_says_what_it_waits_for(
        qtbot, window, tmp_path, monkeypatch):
    import mofusion_gui.song_analysis as analysis
    w = window
    song = write_clicks(tmp_path / "clicks.wav", 6.0)
    release = threading.Event()
    real = analysis.song_beats

    def held(music, *a):                      # the worker's beat tracking waits until the test has looked
        release.wait(WAIT_MS / 1000)
        return real(music, *a)
    monkeypatch.setattr(analysis, "song_beats", held)
    try:
        w.songs.open_audio(song)
        assert w.controls.audio_label.text().startswith("clicks.wav (loading")      # from the first moment
        qtbot.waitUntil(lambda: w.model.song_status.stage == "beats", timeout=WAIT_MS)
        assert w.controls.audio_label.text() == "clicks.wav (loading: finding the beats…)"
        assert w.controls.tempo.label.text() == "waiting for the song's beats…"
        qtbot.waitUntil(lambda: w.timeline.pyramid is not None and w.timeline.drawn_points > 0, timeout=WAIT_MS)
        assert w.model.audio is None
        assert w.timeline.pyramid.duration == pytest.approx(6.0, abs=0.01)     # the whole song, drawn early
        assert w.generation.generate() is None
        assert "waiting for the song's beats" in w.statusBar().currentMessage()
    finally:
        release.set()
    with qtbot.waitSignal(w.generation_applied, timeout=WAIT_MS):
        pass                                  # the generation asked for runs once the song is there
    assert w.controls.audio_label.text() == "clicks.wav" and w.model.audio is not None


def test_a_silent_song_loads_and_says_the_dance_follows_the_styles_tempo(qtbot, window, tmp_path):
    w = window
    silent = tmp_path / "silence.wav"
    sf.write(silent, np.zeros(16000 * 3, np.float32), 16000)
    load_song(qtbot, w, silent)
    assert w.model.tempo.bpm is None and w.controls.tempo.label.text() == "no beat found"
    assert not w.controls.tempo.halve.isEnabled() and w.controls.tempo.bpm.isEnabled()
    locked = w.model.settings.sampling.tempo_lock and w.generation.checkpoint_info.config.style_tempo
    assert w.notifications[-1] == ("warning", NO_BEAT if locked else NO_BEAT_UNLOCKED)
    with qtbot.waitSignal(w.generation_applied, timeout=WAIT_MS):
        w.generation.generate()              # a dance to silence is made, not refused


def test_a_song_shorter_than_the_dance_is_noted_beside_the_metrics(qtbot, window, tmp_path):
    w = window
    load_song(qtbot, w, write_clicks(tmp_path / "short.wav", 0.5))
    w.model.update_settings(length_s=2.0)
    with qtbot.waitSignal(w.generation_applied, timeout=WAIT_MS):
        w.generation.generate()
    assert w.metrics_panel.note.text() == "1.5 s of the dance has no music"
    assert not w.metrics_panel.note.isHidden()
