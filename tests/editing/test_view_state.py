"""What the views follow on the editing model, without Qt: the one clock (frame and subframe), playing or not,
the sampling progress, the bones' diagnostic, a live take's frame, a video being rendered, the live input's
status, and what the 3D view shows at the clock (``core.editing.display.shown``)."""
from __future__ import annotations

import numpy as np
import pytest
from test_editor_model import Heard, loaded_model

from core.editing.display import ON_SCREEN, Overlays, diagnostic_values, kinematic_beats, shown, trail
from core.editing.live_status import LiveStatus
from core.editing.model import EditorModel, MotionState, Progress
from core.editing.pins import Pin, Pins
from core.skeleton import SMPL22


def motion(n=40, seed=0) -> np.ndarray:
    return np.random.default_rng(seed).normal(size=(n, SMPL22.n_joints, 3)).astype(np.float32)


def dancing(n=40) -> EditorModel:
    md = loaded_model()
    m = motion(n)
    md.restore_motion_state(MotionState(m, (m, motion(n, seed=1), motion(n, seed=2)), 0))
    return md


def test_the_clock_moves_by_frames_and_within_a_frame_and_says_which():
    md = dancing()
    heard = Heard(md)
    md.set_playhead(10, 0.25)
    assert (md.current_frame, md.subframe) == (10, 0.25) and heard.names() == ["playhead_changed"]
    md.set_playhead(10, 0.5)                          # the same frame, a later moment of it
    assert md.subframe == 0.5 and heard.names()[-1] == "subframe_changed"
    md.set_playhead(10, 0.5)                          # nothing moved: nothing said
    assert len(heard.log) == 2
    md.current_frame = 10                             # a whole frame: the moment goes back to its start
    assert md.subframe == 0.0 and heard.names()[-1] == "subframe_changed"
    md.set_playhead(500, 0.7)                         # clamped to the last frame, which has no next
    assert (md.current_frame, md.subframe) == (39, 0.0) and heard.log[-1] == ("playhead_changed", (39,))
    with pytest.raises(ValueError, match="finite"):
        md.set_playhead(3, float("nan"))


def test_playing_progress_and_diagnostic_are_said_once_per_change():
    md = dancing()
    heard = Heard(md)
    md.set_playing(True, audible=False)
    md.set_playing(True, audible=False)
    assert md.playing and not md.audible and heard.log == [("playing_changed", (True,))]
    md.set_playing(False)
    assert not md.playing and not md.audible and heard.names() == ["playing_changed"] * 2
    md.set_progress(Progress(0, 4))
    md.set_progress(Progress(0, 4))
    md.set_progress(Progress(2, 4, 12.5))
    assert md.progress == Progress(2, 4, 12.5) and heard.names()[2:] == ["progress_changed"] * 2
    md.set_progress(None)
    assert md.progress is None and heard.names()[-1] == "progress_changed"
    with pytest.raises(ValueError):
        Progress(-1, 4)
    with pytest.raises(TypeError):
        md.set_progress((1, 4))
    md.set_diagnostic("foot skating")
    assert md.diagnostic == "foot skating" and heard.names()[-1] == "diagnostic_changed"
    values, label = diagnostic_values(md)
    assert values.shape == (len(SMPL22.bones),) and label == "foot skating (% of frames)"
    with pytest.raises(ValueError, match="unknown diagnostic"):
        md.set_diagnostic("colourful")
    md.set_diagnostic("none")
    assert diagnostic_values(md) == (None, "")


def test_the_view_shows_the_motion_between_frames_with_its_ghosts_and_its_trail():
    md = dancing()
    md.set_pins(Pins((Pin.from_motion("keyframe", md.motion, 5, 6),)))
    md.set_playhead(10, 0.25)
    s = shown(md)
    np.testing.assert_allclose(s.pose, 0.75 * md.motion[10] + 0.25 * md.motion[11], atol=1e-6)
    assert len(s.ghosts) == 1 + 2                     # the keyframe's pose, the two other candidates
    np.testing.assert_allclose(s.ghosts[0], md.motion[5], atol=1e-6)
    np.testing.assert_array_equal(trail(md), md.motion[:, 0].astype(np.float64))
    # while sampling: the preview's first sample, the others as ghosts (with the keyframe's)
    preview = np.stack([motion(40, seed=5), motion(40, seed=6)])
    md.set_preview(preview)
    s = shown(md)
    np.testing.assert_allclose(s.pose, 0.75 * preview[0, 10] + 0.25 * preview[0, 11], atol=1e-6)
    assert len(s.ghosts) == 2
    assert shown(EditorModel()) is None and trail(EditorModel()) is None


def test_a_live_frame_takes_the_motions_place_until_it_is_cleared():
    md = dancing()
    heard = Heard(md)
    pose = motion(1, seed=9)[0]
    md.set_live_frame(7, pose)
    assert md.live_index == 7 and heard.names() == ["live_pose_changed"]
    assert not md.live_pose.flags.writeable
    s = shown(md)
    np.testing.assert_allclose(s.pose, pose, atol=1e-6)
    assert s.ghosts == [] and trail(md) is None       # the take is not the motion: neither its ghosts nor its path
    with pytest.raises(ValueError, match="one pose"):
        md.set_live_frame(8, np.zeros((5, 3)))
    md.set_live_frame(None)
    md.set_live_frame(None)                           # already the motion: nothing said
    assert md.live_pose is None and heard.names() == ["live_pose_changed"] * 2
    np.testing.assert_array_equal(shown(md).pose, md.motion[md.current_frame])


def test_a_video_renders_the_motion_itself_with_its_own_overlays():
    md = dancing()
    md.set_pins(Pins((Pin.from_motion("keyframe", md.motion, 5, 6),)))
    md.set_preview(np.stack([motion(40, seed=5)]))
    md.set_live_frame(3, motion(1, seed=9)[0])
    heard = Heard(md)
    md.set_rendering(Overlays(keyframes=True, candidates=False, trail=False))
    assert heard.names() == ["rendering_changed"]
    md.current_frame = 12
    s = shown(md)
    np.testing.assert_array_equal(s.pose, md.motion[12])   # neither the preview nor the live take
    assert len(s.ghosts) == 1 and trail(md) is None
    md.set_rendering(Overlays(keyframes=False, candidates=True, trail=True))
    assert len(shown(md).ghosts) == 2 and trail(md) is not None
    with pytest.raises(TypeError):
        md.set_rendering({"trail": True})
    md.set_rendering(None)
    assert md.rendering is None and ON_SCREEN == Overlays()
    assert shown(md).ghosts == [] and heard.names()[-1] == "rendering_changed"     # the live take again


def test_the_live_status_is_checked_offered_inputs_and_said_when_it_changes():
    md = EditorModel()
    heard = Heard(md)
    st = md.live_status
    assert st.state == "idle" and not st.running and st.stats == "latency —"
    st = st.replaced(inputs=[("Mic (hw)", "mic")]).offering("File: a.wav", "file:/a.wav")
    assert st.inputs == (("Mic (hw)", "mic"), ("File: a.wav", "file:/a.wav")) and st.input == "file:/a.wav"
    assert st.offering("File: a.wav", "file:/a.wav").inputs == st.inputs            # offered once
    md.set_live_status(st)
    md.set_live_status(st)
    assert md.live_status == st and heard.names() == ["live_status_changed"]
    md.set_live_status(st.replaced(state="live", line="Live: listening to mic"))
    assert md.live_status.running and heard.names() == ["live_status_changed"] * 2
    with pytest.raises(ValueError, match="not 'dancing'"):
        st.replaced(state="dancing")
    with pytest.raises(ValueError, match="level"):
        st.replaced(level="loud")
    with pytest.raises(ValueError, match="once"):
        LiveStatus(inputs=(("a", "x"), ("b", "x")))
    with pytest.raises(TypeError):
        md.set_live_status({"state": "idle"})


def test_announcements_store_nothing_and_the_kinematic_beats_are_the_motions():
    md = EditorModel()
    heard = Heard(md)
    md.announce_skeleton(SMPL22)
    md.request_reframe()
    assert heard.log == [("skeleton_announced", (SMPL22,)), ("reframe_requested", ())] and md.skeleton is None
    assert kinematic_beats(md) is None
    md = dancing(90)
    beats = kinematic_beats(md)
    assert beats is not None and ((beats >= 0) & (beats <= md.duration)).all()
