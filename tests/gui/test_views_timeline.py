"""TimelineView: mouse seeks and scrubs, playhead, waveform pyramid level choice, regions and signals."""
from __future__ import annotations

import numpy as np
import pytest
from PySide6.QtCore import QPoint, QPointF, Qt
from PySide6.QtGui import QWheelEvent
from PySide6.QtWidgets import QApplication

from mofusion_gui.views.timeline import TimelineView, WaveformPyramid

pytestmark = pytest.mark.gui

SR = 22050


def _widget_pos(view: TimelineView, t: float, y: float = 0.0) -> QPoint:
    """Where the time ``t`` (at lane height ``y``) sits on the plot's viewport widget."""
    scene = view.view_box.mapViewToScene(QPointF(t, y))
    return view.plot_widget.mapFromScene(scene)


def _seconds_per_pixel(view: TimelineView) -> float:
    x0, x1 = view.visible_range()
    return (x1 - x0) / view.view_box.width()


def _song(seconds: float) -> np.ndarray:
    rng = np.random.default_rng(0)
    t = np.arange(int(seconds * SR)) / SR
    envelope = 0.2 + 0.8 * (np.sin(2 * np.pi * 2.0 * t) > 0.6)
    return (envelope * rng.standard_normal(len(t)) * 0.3).astype(np.float32)


def test_pyramid_levels_are_true_min_max():
    x = np.random.default_rng(1).standard_normal(1001).astype(np.float32)
    pyr = WaveformPyramid(x, 1000.0, min_bins=4)
    peak = np.abs(x).max()
    for k in range(1, pyr.n_levels):
        mins, maxs = pyr.level(k)
        b = 2 ** k
        padded = np.concatenate([x, np.full(len(mins) * b - len(x), x[-1])]) / peak
        np.testing.assert_allclose(mins, padded.reshape(-1, b).min(1), rtol=1e-6)
        np.testing.assert_allclose(maxs, padded.reshape(-1, b).max(1), rtol=1e-6)
    stereo = np.column_stack([x, -x])
    assert WaveformPyramid(stereo, 1000.0).level(0)[0].shape == (1001,)
    with pytest.raises(ValueError, match="NaN"):
        WaveformPyramid(np.array([0.0, np.nan]), 1000.0)


def test_click_emits_seek_at_the_clicked_time(timeline, qtbot):
    timeline.set_duration(10.0)
    pos = _widget_pos(timeline, 3.7)
    with qtbot.waitSignal(timeline.seek_requested, timeout=2000) as blocker:
        qtbot.mouseClick(timeline.plot_widget.viewport(), Qt.MouseButton.LeftButton, pos=pos)
    assert blocker.args[0] == pytest.approx(3.7, abs=2 * _seconds_per_pixel(timeline))


def test_drag_emits_scrub_times(timeline, qtbot):
    timeline.set_duration(10.0)
    vp = timeline.plot_widget.viewport()
    seen = []
    timeline.scrub.connect(seen.append)
    qtbot.mousePress(vp, Qt.MouseButton.LeftButton, pos=_widget_pos(timeline, 2.0))
    for t in (2.5, 3.0, 4.0):
        qtbot.mouseMove(vp, _widget_pos(timeline, t))
        qtbot.wait(5)
    qtbot.mouseRelease(vp, Qt.MouseButton.LeftButton, pos=_widget_pos(timeline, 4.0))
    assert len(seen) >= 2
    assert seen[-1] == pytest.approx(4.0, abs=2 * _seconds_per_pixel(timeline))
    assert seen == sorted(seen)


def test_playhead_moves_and_keeps_itself_in_view(timeline):
    timeline.set_duration(20.0)
    timeline.set_playhead(4.25)
    assert timeline.playhead.value() == pytest.approx(4.25)
    timeline.set_visible_range(0.0, 2.0)
    timeline.set_playhead(9.0)
    x0, x1 = timeline.visible_range()
    assert x0 <= 9.0 <= x1 and x1 - x0 == pytest.approx(2.0)
    timeline.follow_playhead = False
    timeline.set_playhead(15.0)
    assert timeline.visible_range() == pytest.approx((x0, x1))


def test_pyramid_of_a_long_song_keeps_little_and_draws_the_same_bins():
    """A 3-minute song: the levels kept are a small fraction of the samples (which are shared, not copied), and
    every level, kept or reduced when drawn, holds the true min/max of its bins."""
    sr = 44100
    x = np.random.default_rng(2).standard_normal(180 * sr).astype(np.float32)
    pyr = WaveformPyramid(x, sr)
    assert pyr.nbytes <= x.nbytes / 15         # a quarter of a byte per sample; it was three times the samples
    peak = np.abs(x).max()
    for k in (1, 5, WaveformPyramid.STORED_FROM, 9):
        b = 2 ** k
        t0, t1 = 61.0, 61.0 + 2000 * b / sr
        xs, ys = pyr.segment(k, t0, t1)
        i0 = int(round(xs[0] * sr / b - 0.5))
        bins = x[i0 * b:(i0 + len(xs) // 2) * b].reshape(-1, b) / peak
        np.testing.assert_allclose(ys[0::2], bins.min(1), rtol=1e-6)
        np.testing.assert_allclose(ys[1::2], bins.max(1), rtol=1e-6)


def test_pyramid_picks_coarser_levels_when_zoomed_out(timeline, qtbot):
    samples = _song(60.0)
    timeline.set_audio(samples, SR)
    assert timeline.duration == pytest.approx(60.0, abs=1e-3)
    width = timeline.view_box.width()
    full_level, full_points = timeline.waveform_level, timeline.drawn_points
    assert full_level > 8 and 0 < full_points <= 4 * width

    timeline.set_visible_range(30.0, 30.5)
    zoomed_level, zoomed_points = timeline.waveform_level, timeline.drawn_points
    assert zoomed_level < full_level and 0 < zoomed_points <= 4 * width

    timeline.set_visible_range(30.0, 30.02)  # 441 samples over 800 px: the raw samples
    assert timeline.waveform_level == 0 and timeline.drawn_points <= 4 * width

    # the drawn envelope covers the loudest sample of the visible range
    timeline.set_visible_range(12.0, 18.0)
    x, y = timeline.waveform_curve.getData()
    seg = samples[12 * SR:18 * SR] / np.abs(samples).max()
    assert y.max() >= seg.max() - 1e-6 and y.min() <= seg.min() + 1e-6
    assert x.min() <= 12.0 + 1e-3 and x.max() >= 18.0 - 1e-3


def test_wheel_zooms_time_only(timeline, qtbot):
    timeline.set_duration(10.0)
    (_, _), y_before = timeline.view_box.viewRange()
    vp = timeline.plot_widget.viewport()
    pos = QPointF(_widget_pos(timeline, 5.0))
    ev = QWheelEvent(pos, vp.mapToGlobal(pos), QPoint(0, 0), QPoint(0, 240), Qt.MouseButton.NoButton,
                     Qt.KeyboardModifier.NoModifier, Qt.ScrollPhase.NoScrollPhase, False)
    QApplication.sendEvent(vp, ev)
    x0, x1 = timeline.visible_range()
    assert x1 - x0 < 9.0 and x0 <= 5.0 <= x1
    assert timeline.view_box.viewRange()[1] == pytest.approx(y_before)


def test_loop_region_signal_only_from_the_user(timeline, qtbot):
    timeline.set_duration(10.0)
    with qtbot.assertNotEmitted(timeline.loop_changed):
        timeline.set_loop(2.0, 4.0)
    assert timeline.loop() == pytest.approx((2.0, 4.0)) and timeline.loop_region.movable
    # drag the loop's right edge from 4 s to 6 s with the mouse
    vp = timeline.plot_widget.viewport()
    qtbot.mouseMove(vp, _widget_pos(timeline, 4.0))  # hover the edge first, as a hand would
    qtbot.wait(10)
    with qtbot.waitSignal(timeline.loop_changed, timeout=2000) as blocker:
        qtbot.mousePress(vp, Qt.MouseButton.LeftButton, pos=_widget_pos(timeline, 4.0))
        for t in (4.5, 5.2, 6.0):
            qtbot.mouseMove(vp, _widget_pos(timeline, t))
            qtbot.wait(5)
        qtbot.mouseRelease(vp, Qt.MouseButton.LeftButton, pos=_widget_pos(timeline, 6.0))
    tol = 3 * _seconds_per_pixel(timeline)
    assert blocker.args[0] == pytest.approx(2.0, abs=tol) and blocker.args[1] == pytest.approx(6.0, abs=tol)
    timeline.set_loop(None)
    assert timeline.loop() is None


def test_plain_drag_inside_the_loop_scrubs(timeline, qtbot):
    timeline.set_duration(10.0)
    timeline.set_loop(2.0, 6.0)
    vp = timeline.plot_widget.viewport()
    seen = []
    timeline.scrub.connect(seen.append)
    qtbot.mouseMove(vp, _widget_pos(timeline, 3.0))
    qtbot.wait(10)
    with qtbot.assertNotEmitted(timeline.loop_changed):
        qtbot.mousePress(vp, Qt.MouseButton.LeftButton, pos=_widget_pos(timeline, 3.0))
        for t in (3.5, 4.0):
            qtbot.mouseMove(vp, _widget_pos(timeline, t))
            qtbot.wait(5)
        qtbot.mouseRelease(vp, Qt.MouseButton.LeftButton, pos=_widget_pos(timeline, 4.0))
    assert timeline.loop() == pytest.approx((2.0, 6.0))
    assert seen and seen[-1] == pytest.approx(4.0, abs=2 * _seconds_per_pixel(timeline))


def test_window_region_signal(timeline, qtbot):
    timeline.set_duration(10.0)
    timeline.set_window(5.0, 7.0)
    line = timeline.window_region.lines[0]
    with qtbot.waitSignal(timeline.window_changed) as blocker:
        line.setValue(4.0)
        line.sigPositionChangeFinished.emit(line)  # what the end of an edge drag sends
    assert blocker.args == pytest.approx([4.0, 7.0])


def test_beats_keyframes_and_seed(timeline):
    timeline.set_duration(8.0)
    timeline.set_music_beats(np.arange(0.0, 8.0, 0.5))
    timeline.set_kinematic_beats([1.02, 0.51, 2.4])
    timeline.set_keyframes([3.0, 1.0])
    timeline.set_seed_range(0.0, 1.5)
    np.testing.assert_allclose(timeline.keyframe_times(), [1.0, 3.0])
    assert timeline.seed_region.isVisible() and not timeline.seed_region.movable
    assert timeline.seed_region.getRegion() == pytest.approx((0.0, 1.5))
    with pytest.raises(ValueError, match="end after it starts"):
        timeline.set_seed_range(2.0, 1.0)
    with pytest.raises(ValueError, match="positive"):
        timeline.set_duration(0)
