"""A long tempo-locked dance shows its attention maps in the window: the real MainWindow under Xvfb, on the tiny
checkpoint that knows its styles' tempi (window 64 frames), so a 4 s dance to a 140 BPM song is made window by
window at the 108 BPM reference."""
from __future__ import annotations

import pytest
from gui_helpers import write_clicks

pytest.importorskip("pytestqt")
import test_tempo_prompt_style  # noqa: E402
from test_app import generate, load_song  # noqa: E402

from mofusion_gui.views.attention_panel import NO_ATTENTION  # noqa: E402

pytestmark = pytest.mark.gui
styled_ckpt = test_tempo_prompt_style.styled_ckpt
window = test_tempo_prompt_style.window


def test_a_long_locked_dance_has_its_windows_maps_on_the_songs_clock(qtbot, window, tmp_path):
    w, md, panel = window, window.model, window.attention_panel
    load_song(qtbot, w, write_clicks(tmp_path / "clicks140.wav", 8.0, every=60.0 / 140.0))
    assert md.settings.sampling.tempo_lock
    result = generate(qtbot, w, length_s=4.0)          # 120 song frames, about 155 at reference time
    assert result.positions.shape[1] == 120
    att = result.attention
    assert att is not None and md.attention is not None and att["n_frames"] == 120
    spans = [(x["start_frame"], x["start_frame"] + x["n_frames"]) for x in att["windows"]]
    assert len(spans) > 1 and spans[0][0] == 0 and spans[-1][1] == 120      # the windows on the song's frames
    for x in att["windows"]:
        assert x["music_start"] == pytest.approx(x["start_frame"] / md.fps)   # keys from the window's song time
    assert panel.n_windows == len(spans) and panel.n_steps > 1
    assert NO_ATTENTION not in panel.score_text() and "on-beat" in panel.score_text()
    panel.set_selection(level="mid", head=0, step=0)   # levels, heads and the step slider as without the lock
    assert panel.current_image().shape[0] in {b - a for a, b in spans} and "on-beat" in panel.score_text()
