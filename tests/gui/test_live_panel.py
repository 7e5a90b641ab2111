"""A live session through the window (File > Live input…): a click track played in real time as the input, the
tiny random-init model; the latency line is shown and the viewport is posed with the dance's frames in order, on
the audio clock, and the take opens in the editor."""
from __future__ import annotations

import re
import time

import numpy as np
import pytest
from gui_helpers import open_editor, write_clicks

pytest.importorskip("pytestqt")
from PySide6.QtCore import Qt  # noqa: E402

pytestmark = pytest.mark.gui

WAIT_MS = 30000
LINE = re.compile(r"^latency p50 (\d+) ms, p95 (\d+) ms; overruns (\d+); frames (\d+)$")


@pytest.fixture
def window(qtbot, tiny_ckpt, tmp_path, monkeypatch):
    w = open_editor(qtbot, tiny_ckpt, tmp_path, monkeypatch, WAIT_MS)
    yield w
    w.close()


def test_a_live_session_shows_its_latency_follows_the_audio_clock_and_opens_as_a_project(qtbot, window,
                                                                                           tmp_path):
    w = window
    song = write_clicks(tmp_path / "clicks.wav", 5.0)
    posed = []                                  # (wall time, pose) each time the viewport is posed
    real_set_pose = w.viewport.set_pose

    def set_pose(pose):
        posed.append((time.perf_counter(), np.array(pose, copy=True)))
        real_set_pose(pose)
    w.viewport.set_pose = set_pose

    w.act_live.trigger()
    assert w.live_dock.isVisible()
    panel, live = w.live_panel, w.live
    live.out_dir = tmp_path / "takes"
    live.options = {"steps": 2, "window": 32, "first": 16}      # the live tests' small windows
    panel.add_file(song)
    assert panel.input_name() == f"file:{song}"
    started = time.perf_counter()
    qtbot.mouseClick(panel.start_button, Qt.MouseButton.LeftButton)
    assert not panel.start_button.isEnabled()

    # while it runs: the latency line, well formed, with measured numbers
    qtbot.waitUntil(lambda: LINE.match(panel.stats_text()) is not None, timeout=WAIT_MS)
    assert live.session is not None and live.session.recording
    session = live.session
    # one model in memory: the take generates with the editor's Pipeline, on the engine's thread
    assert session.pipe is w.service._engine._pipeline
    assert not any(t.name == "live-generate" for t in session._threads)
    # the file ends after 5 s: the session stops by itself and keeps the take
    qtbot.waitUntil(lambda: live.result is not None, timeout=WAIT_MS)
    result = live.result
    assert result.error is None, result.error
    assert live.session is None                  # kept on disk, the take's buffers are let go
    assert panel.start_button.isEnabled() and "Kept" in panel.message_text()
    m = LINE.match(panel.stats_text())
    assert m is not None, panel.stats_text()
    assert int(m.group(4)) == result.stats.frames == session.player.n_frames > 0
    assert int(m.group(1)) <= int(m.group(2))

    # the viewport was posed with the dance's frames, each once, in order: the indices it drew, recovered from
    # the poses it was given
    motion = session.player.motion()
    seen = [(t, p) for t, p in posed if t >= started]
    index = [int(np.flatnonzero([np.array_equal(p, f) for f in motion])[0]) for _, p in seen]
    assert index == live.drawn
    assert all(b > a for a, b in zip(index, index[1:], strict=False))            # none shown twice, none backwards
    stats = result.stats
    assert index[0] == stats.first_shown
    assert sum(b - a - 1 for a, b in zip(index, index[1:], strict=False)) == stats.display_skipped
    assert len(index) + stats.display_skipped == stats.shown     # what the player reports shown, all drawn
    assert stats.shown == stats.frames - stats.first_shown      # to the last frame made
    # on the audio clock: no frame is drawn before its sound reached the input
    t0, fps = session.clock.t0, session.player.fps
    assert all(t >= t0 + k / fps for (t, _), k in zip(seen, index, strict=True))
    assert len(stats.latencies) == stats.shown and min(stats.latencies) > 0

    # the take opens in the editor as a project with its audio
    assert panel.open_button.isVisible()
    qtbot.mouseClick(panel.open_button, Qt.MouseButton.LeftButton)
    qtbot.waitUntil(lambda: w.model.motion is not None and w.model.audio is not None, timeout=WAIT_MS)
    assert w.model.motion.shape[0] == stats.frames
    assert w.model.project_path == str(result.project)


def test_an_input_that_cannot_be_played_is_named_in_the_panel(qtbot, window, tmp_path):
    w = window
    bad = tmp_path / "not_audio.wav"
    bad.write_bytes(b"this is not a sound")
    w.act_live.trigger()
    w.live.out_dir = tmp_path / "takes"
    w.live_panel.add_file(bad)
    qtbot.mouseClick(w.live_panel.start_button, Qt.MouseButton.LeftButton)
    qtbot.waitUntil(lambda: not w.live.running, timeout=WAIT_MS)
    text = w.live_panel.message_text()
    assert text.startswith("Could not start: the file input cannot be played") and "not_audio.wav" in text, text
    assert w.live_panel.start_button.isEnabled() and not w.live_panel.stop_button.isEnabled()
    assert w.live.session is None
