"""The views follow the editing model by themselves: each is built alone beside a bare ``EditorModel`` (no window,
no controller) and is changed only through the model. The 3D view is posed by the model's clock (its frame, the
moment within it, a live take's frame, a video's frame), the timeline, the attention panel and the status bar
follow its playhead (at once when the clock stands, at most every so often while it runs), the status bar its
sampling progress and playing state, and the Live panel its live status."""
from __future__ import annotations

import numpy as np
import pytest
import viewport_probe as probe

from core.editing.display import Overlays
from core.editing.live_status import LiveStatus
from core.editing.model import AudioData, CheckpointInfo, EditorModel, MotionState, Progress
from core.editing.pins import Pin, Pins
from core.skeleton import SMPL22
from mofusion_gui.views import FallbackViewport, SkeletonViewport, opengl_available
from mofusion_gui.views.live_panel import LivePanel
from mofusion_gui.views.playhead import INDICATOR_MS
from mofusion_gui.views.status_indicators import StatusIndicators

pytestmark = pytest.mark.gui


def dance(n=60, seed=0) -> np.ndarray:
    from core.testing import rest_pose
    rng = np.random.default_rng(seed)
    m = np.repeat(rest_pose()[None], n, axis=0).astype(np.float32)
    m[:, :, 0] += np.linspace(0.0, 2.0, n, dtype=np.float32)[:, None]            # it walks
    return m + 0.02 * rng.standard_normal(m.shape).astype(np.float32)


def loaded(n=60) -> EditorModel:
    md = EditorModel()
    md.set_checkpoint(CheckpointInfo(path=None, skeleton=SMPL22, fps=30.0, card=None, window=120,
                                     has_music=True, has_text=False))
    m = dance(n)
    md.restore_motion_state(MotionState(m, (m, dance(n, seed=1)), 0))
    return md


@pytest.fixture(params=["opengl", "fallback"])
def viewport(request, qtbot):
    if request.param == "opengl":
        ok, reason = opengl_available()
        if not ok:
            pytest.skip(reason)
        vp = SkeletonViewport()
    else:
        vp = FallbackViewport("no OpenGL (test)")
    qtbot.addWidget(vp)
    vp.resize(480, 360)
    vp.show()
    qtbot.waitExposed(vp)
    yield vp
    vp.shutdown()


def test_the_model_s_clock_poses_the_viewport_without_any_controller(viewport):
    vp, md = viewport, EditorModel()
    vp.watch(md)
    md.announce_skeleton(SMPL22)                      # the rest pose while the model loads
    if vp.can_render:
        assert vp.pose is not None and vp.pose.shape == (22, 3)
    md.set_checkpoint(CheckpointInfo(path=None, skeleton=SMPL22, fps=30.0, card=None, window=120,
                                     has_music=True, has_text=False))
    m = dance()
    md.restore_motion_state(MotionState(m, (m, dance(seed=1)), 0))
    np.testing.assert_allclose(vp.pose, m[0], atol=1e-6)
    md.current_frame = 12
    np.testing.assert_allclose(vp.pose, m[12], atol=1e-6)
    md.set_playhead(12, 0.25)                         # smooth playback: a moment between two frames
    np.testing.assert_allclose(vp.pose, 0.75 * m[12] + 0.25 * m[13], atol=1e-5)
    # a live take's frame takes the motion's place, and gives it back
    live = dance(1, seed=7)[0] + np.array([5.0, 0.0, 0.0], np.float32)
    md.set_live_frame(3, live)
    np.testing.assert_allclose(vp.pose, live, atol=1e-6)
    md.set_live_frame(None)
    np.testing.assert_allclose(vp.pose, 0.75 * m[12] + 0.25 * m[13], atol=1e-5)
    # a sampling preview is shown while sampling; a video being rendered shows the motion itself
    preview = dance(60, seed=3)[None] + np.float32(1.0)
    md.set_preview(preview)
    md.current_frame = 20
    np.testing.assert_allclose(vp.pose, preview[0, 20], atol=1e-6)
    md.set_rendering(Overlays(keyframes=False, candidates=False, trail=False))
    np.testing.assert_allclose(vp.pose, m[20], atol=1e-6)
    md.set_rendering(None)
    np.testing.assert_allclose(vp.pose, preview[0, 20], atol=1e-6)


@pytest.mark.parametrize("viewport", ["opengl"], indirect=True)      # the fallback view draws no overlays
def test_the_viewport_draws_the_model_s_ghosts_trail_and_bone_colours(viewport):
    vp, md = viewport, loaded()
    vp.watch(md)
    md.set_checkpoint(md.checkpoint)                  # watched after loading: the same checkpoint again draws it
    md.current_frame = 10
    assert probe.visible_ghosts(vp) == 1              # the other candidate
    assert probe.actor(vp, "trail").GetVisibility()
    md.set_pins(Pins((Pin.from_motion("keyframe", md.motion, 5, 6),)))
    assert probe.visible_ghosts(vp) == 2              # and the keyframe's pose
    md.set_rendering(Overlays(keyframes=True, candidates=False, trail=False))      # a video's own overlays
    assert probe.visible_ghosts(vp) == 1 and not probe.actor(vp, "trail").GetVisibility()
    md.set_rendering(None)
    assert probe.visible_ghosts(vp) == 2 and probe.actor(vp, "trail").GetVisibility()
    md.set_live_frame(0, md.motion[0])                # a live take: no ghosts, no path of the motion
    assert probe.visible_ghosts(vp) == 0 and not probe.actor(vp, "trail").GetVisibility()
    md.set_live_frame(None)
    md.set_diagnostic("bone-length error")
    assert probe.scalar_bar_titles(vp) == ["bone length std (mm)"]
    md.set_diagnostic("none")
    assert probe.scalar_bar_titles(vp) == []


def test_the_timeline_follows_the_song_the_dance_and_the_playhead(qtbot, timeline):
    md = EditorModel()
    timeline.watch(md)
    sr = 8000
    samples = (0.5 * np.sin(np.arange(10 * sr) / 30.0)).astype(np.float32)
    md.set_checkpoint(CheckpointInfo(path=None, skeleton=SMPL22, fps=30.0, card=None, window=120,
                                     has_music=True, has_text=False))
    md.set_audio(AudioData(path=None, samples=samples, sr=sr, beats=np.arange(0.5, 10.0, 0.5)))
    assert timeline.duration == pytest.approx(10.0) and timeline.pyramid is not None
    md.restore_motion_state(MotionState(dance(60)))   # a 2 s dance on a 10 s song: the view shows the dance
    x0, x1 = timeline.visible_range()
    assert x0 == pytest.approx(0.0) and x1 == pytest.approx(2.1, abs=0.01)
    md.current_frame = 30                             # the clock stands: the playhead follows at once
    assert timeline.playhead.value() == pytest.approx(1.0)
    md.set_playing(True)                              # it runs: at most every INDICATOR_MS
    md.current_frame = 31
    md.current_frame = 32
    assert timeline.playhead.value() in (pytest.approx(31 / 30), pytest.approx(1.0))
    qtbot.waitUntil(lambda: timeline.playhead.value() == pytest.approx(32 / 30), timeout=10 * INDICATOR_MS)
    md.current_frame = 40
    md.set_playing(False)                             # stopped: where it stopped, at once
    assert timeline.playhead.value() == pytest.approx(40 / 30)


def test_the_status_bar_follows_progress_playing_and_the_playhead(qtbot):
    from PySide6.QtWidgets import QStatusBar
    bar = QStatusBar()
    qtbot.addWidget(bar)
    bar.show()
    ind = StatusIndicators(bar)
    md = loaded()
    ind.watch(md)
    md.set_progress(Progress(0, 8))
    assert ind.progress.isVisible() and ind.progress.maximum() == 8 and ind.progress.value() == 0
    md.set_progress(Progress(3, 8, 41.6))
    assert ind.progress.value() == 3 and ind.speed_label.text() == "42 ms/step"
    md.set_progress(None)
    assert not ind.progress.isVisible()
    md.set_playing(True, audible=False)
    assert ind.play_label.text() == "▶ playing (silent)"
    md.set_playing(False)
    assert ind.play_label.text() == ""
    md.current_frame = 45
    assert ind.time_label.text() == "0:01.50  frame 45"


def test_the_attention_panel_s_playhead_follows_the_clock_in_a_turn_of_its_own(qtbot):
    from mofusion_gui.views.attention_panel import AttentionPanel
    from mofusion_gui.views.playhead import ATTENTION_PLAYHEAD_MS
    panel = AttentionPanel()
    qtbot.addWidget(panel)
    md = loaded()
    panel.watch(md)
    md.current_frame = 15
    assert panel.playhead.value() == pytest.approx(0.5)
    md.set_playing(True)
    md.current_frame = 30
    assert panel.playhead.value() == pytest.approx(0.5)                 # never in the 3D frame's turn
    qtbot.waitUntil(lambda: panel.playhead.value() == pytest.approx(1.0), timeout=10 * ATTENTION_PLAYHEAD_MS)


def test_the_live_panel_shows_the_model_s_live_status(qtbot):
    panel = LivePanel()
    qtbot.addWidget(panel)
    md = EditorModel()
    panel.watch(md)
    chosen = []
    panel.input_chosen.connect(chosen.append)
    st = LiveStatus(inputs=(("Mic (hw:0)", "mic"), ("Monitor (pulse)", "monitor")))
    md.set_live_status(st)
    assert [panel.input_box.itemData(i) for i in range(panel.input_box.count())][:2] == ["mic", "monitor"]
    assert panel.input_name() == "mic" and panel.start_button.isEnabled() and not panel.stop_button.isEnabled()
    md.set_live_status(st.offering("File: clicks.wav", "file:/tmp/clicks.wav"))      # a file chosen in the dialog
    assert panel.input_name() == "file:/tmp/clicks.wav"
    panel.input_box.activated.emit(1)                  # the user picks an input: the panel says which
    assert chosen == ["monitor"]
    md.set_live_status(md.live_status.replaced(state="live", line="Live: listening to mic",
                                               stats="latency p50 80 ms, p95 120 ms; overruns 0; frames 12"))
    assert not panel.start_button.isEnabled() and panel.stop_button.isEnabled()
    assert panel.state_label.text() == "Live: listening to mic" and panel.stats_text().startswith("latency p50 80")
    md.set_live_status(md.live_status.replaced(state="idle", line="", level="error", message="Error: gone",
                                               take="/tmp/take.mofusion"))
    assert panel.start_button.isEnabled() and panel.state_label.text() == "Stopped"
    assert panel.message_text() == "Error: gone" and not panel.open_button.isHidden()
    assert panel.open_button.toolTip() == "/tmp/take.mofusion"
