"""The song's beats follow the prompt's style in the window: the real MainWindow under Xvfb, on a tiny random-init
checkpoint that knows two styles and their tempi. Naming the waltz (in the prompt or the style menu) puts the song's
tracked beats at the waltz's level, on the beat grid and in the music a request is made with, without the song
being analysed again; a tempo correction keeps its beats whatever the prompt names later."""
from __future__ import annotations

import numpy as np
import pytest
from gui_helpers import open_editor, write_clicks

pytest.importorskip("pytestqt")
from test_app import STEPS, WAIT_MS, load_song  # noqa: E402

pytestmark = pytest.mark.gui
STYLES = {"waltz": "a waltz", "tango": "a tango"}


@pytest.fixture(scope="module")
def styled_ckpt(tmp_path_factory):
    import torch

    from core.io.checkpoint import save_checkpoint
    from core.model import MoFusionUNet
    from core.testing import tiny_config
    ucfg, config = tiny_config()
    config["conditioning"]["styles"] = dict(STYLES)
    config["conditioning"]["style_tempo"] = {"all": 108.0, "waltz": 87.0, "tango": 129.0}
    torch.manual_seed(0)
    return save_checkpoint(tmp_path_factory.mktemp("styled_ckpt"), MoFusionUNet(ucfg).state_dict(), config,
                           card_markdown="# Tiny test model with styles\n\nRandomly initialised; for tests only.\n")


@pytest.fixture
def window(qtbot, styled_ckpt, tmp_path, monkeypatch, waiter):
    w = open_editor(qtbot, styled_ckpt, tmp_path, monkeypatch, WAIT_MS)
    qtbot.waitUntil(lambda: w.model.checkpoint is not None, timeout=WAIT_MS)
    w.model.update_settings(length_s=2.0, steps=STEPS)
    w.waiter = waiter
    yield w
    w.close()


def grid(w) -> np.ndarray:
    x, _ = w.timeline._music_beats.getData()
    return np.asarray(x if x is not None else [])[::2]


def test_naming_the_waltz_relevels_the_songs_beats_without_analysing_it_again(qtbot, window, tmp_path, monkeypatch):
    import mofusion_gui.song_analysis as analysis
    w, md, t = window, window.model, window.controls.tempo
    calls = []
    real = analysis.track_beats

    def counted(*a, **kw):
        calls.append(1)
        return real(*a, **kw)
    monkeypatch.setattr(analysis, "track_beats", counted)
    load_song(qtbot, w, write_clicks(tmp_path / "clicks140.wav", 8.0, every=60.0 / 140.0))
    assert calls == [1] and md.beat_style is None
    assert md.tempo.bpm == pytest.approx(140.0, rel=0.04) and t.label.text().endswith("(tracked)")
    assert "waltz" in md.audio.levels                                     # found with the song, at load

    w.controls.text.setText("a slow waltz")
    w.controls.text.editingFinished.emit()                                # what Enter or leaving the field does
    assert md.beat_style == "waltz"
    assert md.tempo.bpm == pytest.approx(70.0, rel=0.04) and t.label.text() == f"{md.tempo.label()} (tracked)"
    np.testing.assert_allclose(grid(w), md.audio.levels["waltz"])          # the beat grid
    job = w.generation.job(60, "generate", "Generate")
    np.testing.assert_allclose(job.music.beats, md.audio.levels["waltz"])  # the tempo lock's beats
    assert job.text.startswith("a slow waltz") and calls == [1]           # no second analysis

    w.controls.text.setText("")
    w.controls.text.editingFinished.emit()
    assert md.beat_style is None and md.tempo.bpm == pytest.approx(140.0, rel=0.04)
    w.controls.style.setCurrentIndex(w.controls.style.findText("waltz"))  # the style menu names it too
    assert md.beat_style == "waltz" and md.tempo.bpm == pytest.approx(70.0, rel=0.04)


def test_a_tempo_correction_keeps_its_beats_when_the_prompt_names_another_style(qtbot, window, tmp_path):
    w, md, t = window, window.model, window.controls.tempo
    load_song(qtbot, w, write_clicks(tmp_path / "clicks140.wav", 8.0, every=60.0 / 140.0))
    w.controls.style.setCurrentIndex(w.controls.style.findText("waltz"))
    t.meter.setCurrentIndex(t.meter.findText("3/4"))                     # a correction, on the waltz's beats
    assert md.tempo.corrected and md.tempo_correction.style == "waltz"
    kept = np.array(md.beats)
    assert 60.0 / np.median(np.diff(kept)) == pytest.approx(70.0, rel=0.04)
    w.controls.style.setCurrentIndex(w.controls.style.findText("tango"))
    assert md.beat_style == "tango"
    np.testing.assert_array_equal(md.beats, kept)                        # the user's correction wins
    assert t.label.text().endswith("3/4 (corrected)")
    w.undo_stack.undo()                                                   # back to the tracked beats, at tango's level
    assert md.tempo_correction is None and md.tempo.bpm == pytest.approx(140.0, rel=0.04)
