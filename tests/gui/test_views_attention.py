"""AttentionPanel: the displayed slice matches the (level, head, step) choice; means; beats; export."""
from __future__ import annotations

import numpy as np
import pytest
from gui_helpers import shown

from mofusion_gui.views.attention_panel import AttentionError, AttentionPanel, resample_to_motion

pytestmark = pytest.mark.gui

STRIDES = {"down0": 1, "down1": 2, "down2": 4, "mid": 8, "up2": 4, "up1": 2, "up0": 1}
N, LA, H = 64, 66, 4


def _maps(n_steps: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    steps = []
    for _ in range(n_steps):
        d = {}
        for name, s in STRIDES.items():
            a = rng.random((H, N // s, LA)).astype(np.float32)
            d[name] = a / a.sum(-1, keepdims=True)
        steps.append(d)
    return steps


@pytest.fixture
def panel(qtbot):
    return shown(qtbot, AttentionPanel(), 640, 420)


def test_resample_repeats_each_query_over_its_stride():
    a = np.arange(2 * 3 * 5, dtype=np.float32).reshape(2, 3, 5)
    r = resample_to_motion(a, 4, 12)
    assert r.shape == (2, 12, 5)
    np.testing.assert_array_equal(r[:, 4:8], np.repeat(a[:, 1:2], 4, axis=1))
    np.testing.assert_array_equal(resample_to_motion(a, 4, 14)[:, 12:], a[:, 2:3].repeat(2, axis=1))


def test_slice_for_level_head_and_step(panel):
    maps = _maps(3)
    panel.set_attention(maps, STRIDES, motion_fps=30, audio_fps=31.25, beats_s=[0.5, 1.0, 1.5])
    assert panel.levels == ["mean", "down0", "down1", "down2", "mid", "up2", "up1", "up0"]
    assert panel.n_heads == H and panel.n_steps == 3
    assert panel.selection() == ("mean", "mean", 2)  # defaults: everything averaged, last step

    panel.set_selection(level="mid", head=2, step=1)
    expected = np.repeat(maps[1]["mid"][2], 8, axis=0)
    img = panel.current_image()
    assert img.shape == (N, LA)
    np.testing.assert_allclose(img, expected, rtol=1e-6)
    np.testing.assert_allclose(panel.image_item.image, expected, rtol=1e-6)

    panel.set_selection(level="down1", head=0, step=0)
    np.testing.assert_allclose(panel.current_image(), np.repeat(maps[0]["down1"][0], 2, axis=0), rtol=1e-6)


def test_mean_over_heads_and_levels(panel):
    maps = _maps(2, seed=3)
    panel.set_attention(maps, STRIDES, 30, 31.25)
    panel.set_selection(level="up1", head="mean", step=0)
    np.testing.assert_allclose(panel.current_image(), np.repeat(maps[0]["up1"].mean(0), 2, axis=0), rtol=1e-5)

    panel.set_selection(level="mean", head=1, step="last")
    expected = np.mean([np.repeat(maps[1][k][1], s, axis=0) for k, s in STRIDES.items()], axis=0)
    np.testing.assert_allclose(panel.current_image(), expected, rtol=1e-5)
    # rows of each map are distributions over audio frames, so their means are too
    np.testing.assert_allclose(panel.current_image().sum(1), 1.0, rtol=1e-4)


def test_user_choice_emits_selection_changed(panel, qtbot):
    panel.set_attention(_maps(3), STRIDES, 30, 31.25)
    with qtbot.waitSignal(panel.selection_changed) as blocker:
        panel.level_box.setCurrentIndex(panel.level_box.findText("mid"))
    assert blocker.args == ["mid", "mean", 2]
    panel.last_step_box.setChecked(False)
    assert panel.step_slider.isEnabled()
    with qtbot.waitSignal(panel.selection_changed) as blocker:
        panel.step_slider.setValue(0)
    assert blocker.args == ["mid", "mean", 0]
    with qtbot.waitSignal(panel.selection_changed) as blocker:
        panel.head_box.setCurrentIndex(panel.head_box.findText("3"))
    assert blocker.args == ["mid", 3, 0]


def test_progressive_updates_follow_the_last_step_and_keep_the_choice(panel):
    maps = _maps(5, seed=7)
    panel.set_attention(maps[:2], STRIDES, 30, 31.25)
    panel.set_selection(level="mid", head=1)
    panel.set_attention(maps[:4], STRIDES, 30, 31.25)
    assert panel.selection() == ("mid", 1, 3)
    np.testing.assert_allclose(panel.current_image(), np.repeat(maps[3]["mid"][1], 8, axis=0), rtol=1e-6)


def test_beats_playhead_and_axes_in_seconds(panel):
    beats = [0.5, 1.0, 1.5, 2.0]
    panel.set_attention(_maps(1), STRIDES, 30, 31.25, beats_s=beats)
    rect = panel.image_item.mapRectToParent(panel.image_item.boundingRect())
    assert rect.width() == pytest.approx(N / 30) and rect.height() == pytest.approx(LA / 31.25)
    _, y = panel._beat_lines.getData()
    np.testing.assert_allclose(np.unique(y), beats)
    panel.set_playhead(1.25)
    assert panel.playhead.value() == pytest.approx(1.25)


def test_score_function_sees_the_displayed_map(panel):
    seen = []

    def score(attn):
        seen.append(attn.shape)
        return f"beat score {attn.max():.3f}"

    panel.set_attention(_maps(2), STRIDES, 30, 31.25)
    panel.set_score_function(score)
    assert seen[-1] == (N, LA) and "beat score" in panel.score_text()
    panel.set_score_function(lambda a: 1 / 0)
    assert "score unavailable" in panel.score_text()


def test_export_png_writes_an_image(panel, tmp_path):
    panel.set_attention(_maps(1), STRIDES, 30, 31.25, beats_s=[1.0])
    out = panel.export_png(tmp_path / "attention.png", width=900)
    from PySide6.QtGui import QImage
    img = QImage(str(out))
    assert not img.isNull() and img.width() == 900


def test_inconsistent_maps_are_refused(panel):
    maps = _maps(2)
    bad = [dict(maps[0]), dict(maps[1])]
    bad[1]["mid"] = bad[1]["mid"][:, :, :10]
    with pytest.raises(AttentionError, match="audio frames"):
        panel.set_attention(bad, STRIDES, 30, 31.25)
    with pytest.raises(AttentionError, match="stride"):
        panel.set_attention(maps, {"down0": 1}, 30, 31.25)
    with pytest.raises(AttentionError, match="empty"):
        panel.set_attention([], STRIDES, 30, 31.25)
    panel.set_attention(maps, STRIDES, 30, 31.25)
    with pytest.raises(AttentionError, match="head 9"):
        panel.set_selection(head=9)


def test_slice_cache_is_bounded_and_cleared_with_the_maps(panel, monkeypatch):
    """Scrubbing through every step, level and head keeps at most the cache's bound of slices besides those on
    screen, and clearing the panel lets the maps go."""
    import mofusion_gui.views.attention_panel as ap
    windows = [{"start_frame": 40 * k, "music_start": 40 * k / 30.0, "n_frames": N, "maps": _maps(6, seed=k),
                "labels": list(range(6))} for k in range(3)]
    panel.set_attention(windows, STRIDES, 30.0, 31.25, [0.5, 1.0], n_motion_frames=40 * 2 + N)
    one = panel.slice("mean", "mean", 0, 0).nbytes
    monkeypatch.setattr(ap, "SLICE_CACHE_BYTES", 10 * one)
    for level in panel.levels:
        for head in ["mean"] + list(range(H)):
            for step in range(6):
                panel.set_selection(level=level, head=head, step=step)
                assert panel.cache_bytes <= 10 * one + len(windows) * one
    np.testing.assert_allclose(panel.current_image(), panel.slice(panel.levels[-1], H - 1, 5))
    panel.clear()
    assert panel.cache_bytes == 0 and panel.n_windows == 0


def test_float16_maps_are_shown_as_their_float32_values(panel):
    maps = _maps(2)
    half = [{k: v.astype(np.float16) for k, v in m.items()} for m in maps]
    panel.set_attention(half, STRIDES, 30.0, 31.25, [], n_motion_frames=N)
    exact = [{k: v.astype(np.float16).astype(np.float32) for k, v in m.items()} for m in maps]
    ref = AttentionPanel()
    ref.set_attention(exact, STRIDES, 30.0, 31.25, [], n_motion_frames=N)
    np.testing.assert_allclose(panel.slice("mid", 1, 1), ref.slice("mid", 1, 1), rtol=1e-6)
    np.testing.assert_allclose(panel.slice("mean", "mean", 0), ref.slice("mean", "mean", 0), rtol=1e-5)
    ref.deleteLater()
