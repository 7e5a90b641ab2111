"""The editor window end to end: the real MainWindow under Xvfb with a tiny random-init checkpoint.

The tiny model's motion means nothing; these tests check the machinery: the worker, superseding, pins
resampled exactly, undo/redo, projects, exports, notifications and silent playback.
"""
from __future__ import annotations

import numpy as np
import pytest
import viewport_probe as probe
from gui_helpers import open_editor

pytest.importorskip("pytestqt")
from PySide6.QtCore import QMimeData, QPoint, QPointF, QSettings, Qt, QThread, QUrl  # noqa: E402
from PySide6.QtGui import QDropEvent  # noqa: E402

pytestmark = pytest.mark.gui

STEPS = 4
WAIT_MS = 30000


@pytest.fixture
def window(qtbot, tiny_ckpt, tmp_path, monkeypatch, waiter):
    w = open_editor(qtbot, tiny_ckpt, tmp_path, monkeypatch, WAIT_MS)
    w.model.update_settings(length_s=2.0, steps=STEPS)
    w.waiter = waiter        # the tests' helpers wait for the model's events through it
    yield w
    w.close()


def load_song(qtbot, w, path):
    with w.waiter.event(w.model.audio_changed, timeout=WAIT_MS):
        w.songs.open_audio(path)
    w.model.update_settings(length_s=2.0, steps=STEPS)


def generate(qtbot, w, **settings):
    w.model.update_settings(**settings)
    with qtbot.waitSignal(w.generation_applied, timeout=WAIT_MS) as blocker:
        w.generation.generate()
    return blocker.args[0]


def test_generate_with_a_real_song_streams_previews_metrics_and_attention(qtbot, window, shared_data):
    w = window
    load_song(qtbot, w, shared_data / "music" / "loops_cc0" / "loop_amen.flac")
    assert w.model.audio.beats.size > 0
    assert w.timeline.duration >= w.model.audio.duration - 1e-6
    result = generate(qtbot, w)
    assert w.generation.preview_count > 0
    assert w.model.motion.shape == (60, 22, 3)
    np.testing.assert_array_equal(w.model.motion, result.positions[0])
    names = w.metrics_panel.names()
    for name in ("BAS (FACT)", "BAS (Bailando)", "PFC", "Foot skating", "Bone-length std", "L/R symmetry"):
        assert name in names
    assert w.metrics_panel.value_text("BAS (FACT)") != "—"
    assert w.attention_panel.n_steps > 0          # the panel is visible, so attention was captured
    assert "on-beat" in w.attention_panel.score_text()
    assert "ms/step" in w.indicators.speed_label.text()


def test_pinned_keyframe_is_resampled_exactly_and_undo_redo_restore(qtbot, window, click_wav):
    w = window
    load_song(qtbot, w, click_wav)
    generate(qtbot, w)
    before = np.array(w.model.motion, copy=True)
    w.model.current_frame = 20
    pinned = before[20].copy()
    assert w.act_pin.shortcut().toString() == "K"
    with qtbot.waitSignal(w.generation_applied, timeout=WAIT_MS) as blocker:
        w.act_pin.trigger()                        # K: pin, then the debounced resample
    assert blocker.args[0].job.purpose == "resample"
    after = np.array(w.model.motion, copy=True)
    assert np.abs(after[20] - pinned).max() < 1e-5
    assert np.abs(after - before).max() > 1e-3   # the unpinned frames were redrawn
    assert w.model.pins.keyframes == [20]
    assert w.timeline.keyframe_times().tolist() == pytest.approx([20 / 30.0])

    assert w.undo_stack.count() == 2               # the generation, then the pin with its resample: one step
    assert w.undo_stack.undo_text.endswith("and resample")
    w.undo_stack.undo()                            # the pin and the motion drawn around it, together
    np.testing.assert_array_equal(w.model.motion, before)
    assert not w.model.pins
    w.undo_stack.redo()
    np.testing.assert_array_equal(w.model.motion, after)
    assert w.model.pins.keyframes == [20]
    # a second resample of the same pins is a step of its own
    with qtbot.waitSignal(w.generation_applied, timeout=WAIT_MS):
        w.act_resample.trigger()
    assert w.undo_stack.count() == 3
    w.undo_stack.undo()
    np.testing.assert_array_equal(w.model.motion, after)
    assert w.model.pins.keyframes == [20]


def test_each_motion_is_held_once_by_the_model_and_the_undo_steps(qtbot, window):
    """A generation's and a resample's motions are the very arrays the undo steps hold (no second copy per step:
    a 3-minute dance is 1.4 MB a version)."""
    w = window
    generate(qtbot, w)
    first = w.model.motion
    assert w.undo_stack.command(0).after.motion is first
    w.model.current_frame = 20
    with qtbot.waitSignal(w.generation_applied, timeout=WAIT_MS):
        w.act_pin.trigger()
    before, after = w.undo_stack.command(1).motion
    assert before.motion is first and after.motion is w.model.motion
    w.undo_stack.undo()
    assert w.model.motion is first


def test_debounce_collapses_a_burst_of_pins_into_one_resample(qtbot, window):
    w = window
    generate(qtbot, w)
    applied = []
    w.generation_applied.connect(applied.append)
    for f in (5, 15, 25):
        w.model.current_frame = f
        w.editing.pin_keyframe()
    qtbot.waitUntil(lambda: len(applied) == 1, timeout=WAIT_MS)
    qtbot.wait(400)
    assert len(applied) == 1
    m = w.model.motion
    for f in (5, 15, 25):
        pose = w.model.pins.items[[p.start for p in w.model.pins.items].index(f)].values[0]
        assert np.abs(m[f] - pose).max() < 1e-5


def test_joint_group_and_seed_pins_hold_their_frames(qtbot, window):
    w = window
    generate(qtbot, w)
    w.controls.live_resample.setChecked(False)
    w.model.set_loop(0.0, 0.5)                     # frames 0..14
    w.editing.pin_seed()
    w.editing.pin_group("legs")
    assert w.model.pins.seed_range == (0, 15)
    seed = w.model.motion[:15].copy()
    legs = list(w.model.skeleton.joint_group("legs"))
    rel_legs = (w.model.motion[:15, legs] - w.model.motion[:15, :1]).copy()
    with qtbot.waitSignal(w.generation_applied, timeout=WAIT_MS):
        w.generation.resample()
    m = w.model.motion
    # exact to float32's rounding: the tiny test model's positions reach tens of metres, where two ulps are 1.5e-5
    tol = 4 * float(np.spacing(np.float32(np.abs(seed).max())))
    assert np.abs(m[:15] - seed).max() <= tol
    assert np.abs((m[:15, legs] - m[:15, :1]) - rel_legs).max() <= 2 * tol


def test_project_save_and_reload_round_trips(qtbot, window, click_wav, tmp_path):
    w = window
    load_song(qtbot, w, click_wav)
    generate(qtbot, w, seed=7)
    w.controls.live_resample.setChecked(False)
    w.model.current_frame = 10
    w.editing.pin_keyframe()
    w.model.set_loop(0.2, 0.6)
    w.editing.pin_group("arms")
    saved_motion = np.array(w.model.motion, copy=True)
    saved_rig = np.array(w.model.rig_offsets, copy=True)
    saved_pins = w.model.pins
    bvh_before = w.exports.export("bvh", tmp_path / "before.bvh").read_text()
    path = tmp_path / "dance.mofusion"
    assert w.projects.save_project_to(path)
    assert path.is_file() and w.undo_stack.is_clean

    generate(qtbot, w, seed=8)                     # change everything, then reopen
    w.editing.clear_pins()
    assert not np.array_equal(w.model.motion, saved_motion)
    with w.waiter.event(w.model.audio_changed, timeout=WAIT_MS):
        assert w.projects.open_project(path)
    # the shown motion and its rig come back to the bit (a refit of the motion finds another rig, and under
    # another torch build moved the motion by up to 1.5e-5 m), so the BVH is the one exported before saving
    np.testing.assert_array_equal(w.model.motion, saved_motion)
    np.testing.assert_array_equal(w.model.rig_offsets, saved_rig)
    assert w.exports.export("bvh", tmp_path / "after.bvh").read_text() == bvh_before
    assert len(w.model.pins) == len(saved_pins)
    for a, b in zip(w.model.pins.items, saved_pins.items, strict=True):
        assert (a.kind, a.start, a.end, a.joints, a.group) == (b.kind, b.start, b.end, b.joints, b.group)
        np.testing.assert_allclose(a.values, b.values, rtol=1e-5, atol=1e-5)
    assert w.model.settings.sampling.seed == 7
    assert w.model.audio.path == str(click_wav)
    assert str(path.resolve()) in w.recent.recent_files()


@pytest.mark.timeout(300)      # a hang guard: a FIFO opened for reading waits for a writer that never comes
def test_named_pipes_and_devices_are_refused_by_name_without_blocking(qtbot, window, tmp_path):
    import os
    w = window
    os.mkfifo(tmp_path / "pipe.mofusion")
    assert not w.projects.open_project(tmp_path / "pipe.mofusion")
    assert w.notifications[-1] == ("error", "cannot open pipe.mofusion: the file is a named pipe (FIFO), "
                                            "not a regular file")
    os.mkfifo(tmp_path / "song.ogg")
    with qtbot.waitSignal(w.service.failed, timeout=WAIT_MS):
        w.songs.open_audio(tmp_path / "song.ogg")
    assert w.notifications[-1][0] == "error" and "song.ogg is a named pipe (FIFO)" in w.notifications[-1][1]
    assert not w.songs.import_motion("/dev/zero")
    assert w.notifications[-1] == ("error", "Could not import zero: zero is a character device, not a regular file")
    assert w.model.motion is None and w.model.audio is None       # nothing was replaced


def test_exports_bvh_and_npz_load_back(qtbot, window, tmp_path):
    from core.io.npz import load_motion_npz
    w = window
    generate(qtbot, w)
    bvh = w.exports.export("bvh", tmp_path / "dance.bvh")
    npz = w.exports.export("npz", tmp_path / "dance.npz")
    assert bvh is not None and npz is not None
    positions, fps, skeleton, meta = load_motion_npz(npz)
    np.testing.assert_allclose(positions, w.model.motion, atol=1e-6)
    assert fps == 30.0 and skeleton.n_joints == 22
    text = bvh.read_text()
    assert text.startswith("HIERARCHY")
    motion = text.split("MOTION", 1)[1].strip().splitlines()
    assert motion[0].split() == ["Frames:", "60"]
    rows = [line for line in motion[2:] if line.strip()]
    assert len(rows) == 60 and all(np.isfinite(np.array(r.split(), dtype=float)).all() for r in rows)


def test_nothing_to_export_is_a_notification(qtbot, window, tmp_path):
    assert window.exports.export("bvh", tmp_path / "x.bvh") is None
    assert window.notifications[-1][0] == "error" and "no motion" in window.notifications[-1][1]


def test_superseding_requests_show_only_the_last_and_keep_one_thread(qtbot, window):
    psutil = pytest.importorskip("psutil")
    w = window
    generate(qtbot, w)                             # warm: torch and the thread exist already
    proc = psutil.Process()
    threads_before = proc.num_threads()
    applied = []
    w.generation_applied.connect(applied.append)
    ids = []
    for seed in range(20):
        w.controls.seed.setValue(seed)
        ids.append(w.generation.generate())
    qtbot.waitUntil(lambda: len(applied) == 1, timeout=WAIT_MS)
    qtbot.waitUntil(lambda: not w.service.busy, timeout=WAIT_MS)
    qtbot.wait(300)
    assert len(applied) == 1
    assert applied[0].job_id == ids[-1] and applied[0].seed == 19
    np.testing.assert_array_equal(w.model.motion, applied[0].positions[0])
    assert len(w.findChildren(QThread)) == 1
    assert proc.num_threads() <= threads_before


def test_worker_error_is_a_notification_and_the_app_keeps_working(qtbot, window):
    from core.request_settings import RequestSettings
    from mofusion_gui.jobs import SampleJob
    w = window
    with qtbot.waitSignal(w.service.failed, timeout=WAIT_MS):        # the engine refuses it: no frame to draw
        w.generation.submit(SampleJob(n_frames=0, settings=RequestSettings(steps=2)))
    level, text = w.notifications[-1]
    assert level == "error" and "got 0" in text and "frames long" in text
    assert w.notification.isVisible()
    generate(qtbot, w)                             # same worker, still alive
    assert w.model.motion is not None


def test_candidates_browse_ghosts_and_keep(qtbot, window):
    w = window
    result = generate(qtbot, w, candidates=3)
    assert len(w.model.candidates) == 3 and w.controls.candidate_box.count() == 3
    if w.viewport.can_render:
        assert probe.visible_ghosts(w.viewport) == 2
    w.controls.candidate_box.setCurrentIndex(2)
    np.testing.assert_array_equal(w.model.motion, result.positions[2])
    w.editing.keep_candidate()
    assert w.model.candidates == ()
    np.testing.assert_array_equal(w.model.motion, result.positions[2])
    w.undo_stack.undo()
    assert len(w.model.candidates) == 3


def test_reroll_window_redraws_only_the_window(qtbot, window):
    w = window
    generate(qtbot, w)
    before = np.array(w.model.motion, copy=True)
    w.model.set_window(0.5, 1.0)                   # frames 15..29
    with qtbot.waitSignal(w.generation_applied, timeout=WAIT_MS) as blocker:
        w.generation.reroll()
    assert blocker.args[0].job.purpose == "reroll"
    m = w.model.motion
    outside = np.r_[0:15, 30:60]
    assert np.abs(m[outside] - before[outside]).max() < 1e-5
    assert np.abs(m[15:30] - before[15:30]).max() > 1e-3


def test_dropping_a_song_on_the_window_opens_it(qtbot, window, click_wav):
    w = window
    mime = QMimeData()
    mime.setUrls([QUrl.fromLocalFile(str(click_wav))])
    event = QDropEvent(QPointF(QPoint(50, 50)), Qt.DropAction.CopyAction, mime, Qt.MouseButton.LeftButton,
                       Qt.KeyboardModifier.NoModifier)
    with w.waiter.event(w.model.audio_changed, timeout=WAIT_MS):
        w.dropEvent(event)
    assert w.model.audio.path == str(click_wav)
    assert w.controls.audio_label.text() == "clicks.wav"


def test_playback_without_an_audio_device_plays_silently(qtbot, window, click_wav, monkeypatch):
    import sounddevice as sd
    w = window
    load_song(qtbot, w, click_wav)
    generate(qtbot, w)

    def no_device(*args, **kwargs):
        raise sd.PortAudioError("Error querying device -1")
    monkeypatch.setattr(sd, "query_devices", no_device)
    monkeypatch.setattr(sd, "OutputStream", no_device)
    w.display.seek(0.0)
    w.act_play.trigger()                           # Space
    assert w.playback.playing and not w.playback.audible
    qtbot.waitUntil(lambda: w.model.current_frame > 3, timeout=5000)
    assert "no audio output device" in w.playback.silent_reason
    assert any("Playing silently" in t for _, t in w.notifications)
    w.act_play.trigger()
    assert not w.playback.playing


def test_smooth_playback_shows_poses_between_frames_and_pauses_on_a_frame(qtbot, window, click_wav, monkeypatch):
    import sounddevice as sd
    w = window
    load_song(qtbot, w, click_wav)
    generate(qtbot, w)
    monkeypatch.setattr(sd, "query_devices", lambda *a, **k: (_ for _ in ()).throw(sd.PortAudioError("none")))
    motion, fps = w.model.motion, w.model.fps
    w.display.seek(10 / fps)
    w.act_play.trigger()
    w.playback.pause()                              # the clock stands still; the window still reads it
    playing = [True]                                # the window believes it plays while the test moves the clock
    monkeypatch.setattr(type(w.playback), "playing", property(lambda _self: playing[0]))
    w.display.on_clock(10.25 / fps)                        # a quarter of the way from frame 10 to 11
    assert w.model.current_frame == 10
    np.testing.assert_allclose(w.viewport.pose, 0.75 * motion[10] + 0.25 * motion[11], atol=1e-5)
    w.display.on_clock(12.5 / fps)
    assert w.model.current_frame == 12
    np.testing.assert_allclose(w.viewport.pose, 0.5 * (motion[12] + motion[13]), atol=1e-5)
    playing[0] = False
    w.display.on_playing_changed(False)                    # paused: exactly the frame a pin takes
    np.testing.assert_allclose(w.viewport.pose, motion[12], atol=1e-6)
    w.act_smooth.setChecked(False)
    playing[0] = True
    w.display.on_clock(12.5 / fps)
    np.testing.assert_allclose(w.viewport.pose, motion[12], atol=1e-6)
    playing[0] = False


def test_the_shown_motion_is_a_rig_with_one_length_per_bone(qtbot, window):
    w = window
    sk = w.model.skeleton
    for rigid in (True, False):
        generate(qtbot, w, rigid=rigid)
        assert w.controls.rigid.isChecked() == rigid
        m = w.model.motion
        lengths = np.stack([np.linalg.norm(m[:, j] - m[:, p], axis=-1) for j, p in enumerate(sk.parents) if p >= 0], 1)
        assert lengths.std(axis=0).max() < 1e-4
        offsets = np.linalg.norm(w.model.rig_offsets[1:], axis=-1)
        np.testing.assert_allclose(lengths.mean(axis=0), offsets, rtol=1e-5, atol=1e-5)


def test_autosave_help_and_model_card(qtbot, window, tmp_path):
    w = window
    assert w.autosave.autosave() is None                   # nothing to save yet
    generate(qtbot, w)
    path = w.autosave.autosave()
    assert path is not None and path.is_file()
    from PySide6.QtWidgets import QTextBrowser
    dlg = w.show_shortcuts()
    assert "Pin the current pose as a keyframe" in dlg.findChild(QTextBrowser).toPlainText()
    card = w.show_model_card()
    assert "Tiny test model" in card.findChild(QTextBrowser).toPlainText()
    dlg.close()
    card.close()


def test_mp4_export_renders_the_viewport_with_the_music(qtbot, window, click_wav, tmp_path):
    from core.io.video import probe_video
    w = window
    if not w.viewport.can_render:
        pytest.skip(f"no OpenGL here: {w.viewport.reason}")
    load_song(qtbot, w, click_wav)
    generate(qtbot, w, length_s=0.5)
    out = w.exports.export("mp4", tmp_path / "dance.mp4")
    assert out is not None and out.stat().st_size > 0, w.notifications
    info = probe_video(out)
    assert info["has_audio"]
    assert info["n_frames"] == 15
    assert info["video_duration"] == pytest.approx(0.5, abs=0.05)


def test_a_video_export_steps_the_one_clock_and_the_view_follows_it(qtbot, window, click_wav, tmp_path):
    """The export poses nothing: it steps the display controller's clock frame by frame, the viewport follows the
    model, and the clock goes back to its frame afterwards (the view with it, with its own overlays)."""
    w = window
    if not w.viewport.can_render:
        pytest.skip(f"no OpenGL here: {w.viewport.reason}")
    load_song(qtbot, w, click_wav)
    generate(qtbot, w, length_s=0.5)
    motion, vp = w.model.motion, w.viewport
    w.display.seek(7 / w.model.fps)
    ghosts, shot = probe.visible_ghosts(vp), vp.screenshot
    stepped, pictured = [], []
    w.model.playhead_changed.connect(stepped.append)

    def pictured_screenshot():
        pictured.append((w.model.current_frame, w.model.rendering, vp.pose))
        return shot()
    vp.screenshot = pictured_screenshot
    try:
        assert w.exports.export("mp4", tmp_path / "clock.mp4") is not None, w.notifications
    finally:
        del vp.screenshot
    assert [f for f, _, _ in pictured] == list(range(len(motion)))
    assert all(r is not None and not r.trail for _, r, _ in pictured)       # the default video: no overlays
    for f, _, pose in pictured:
        np.testing.assert_allclose(pose, motion[f], atol=1e-6)
    assert stepped == list(range(len(motion))) + [7]
    assert w.model.current_frame == 7 and w.model.rendering is None
    np.testing.assert_allclose(vp.pose, motion[7], atol=1e-6)
    assert probe.visible_ghosts(vp) == ghosts


def test_mp4_export_at_a_standard_size_with_only_the_overlays_chosen(qtbot, window, click_wav, tmp_path, monkeypatch):
    import shutil
    import subprocess

    import imageio_ffmpeg
    from PySide6.QtWidgets import QFileDialog

    from mofusion_gui.export import VideoOptions
    from mofusion_gui.video_dialog import VideoExportDialog
    w = window
    if not w.viewport.can_render:
        pytest.skip(f"no OpenGL here: {w.viewport.reason}")
    load_song(qtbot, w, click_wav)
    generate(qtbot, w, length_s=0.5)
    w.controls.live_resample.setChecked(False)
    w.model.current_frame = 7
    w.editing.pin_keyframe()                           # a ghost the view shows
    assert probe.visible_ghosts(w.viewport) == 1
    # File > Export > MP4 asks the size and the overlays, then the file; the next export starts from that choice
    offered = []

    def choose(dialog):
        offered.append(dialog.options())
        dialog.size.setCurrentIndex(dialog.size.findData("1080p"))
        dialog.overlays["trail"].setChecked(True)
        return VideoExportDialog.DialogCode.Accepted
    monkeypatch.setattr(VideoExportDialog, "exec", choose)
    monkeypatch.setattr(QFileDialog, "getSaveFileName", lambda *a, **k: (str(tmp_path / "menu.mp4"), ""))
    w.exports.export_dialog("mp4")
    w.exports.export_dialog("mp4")
    assert offered == [VideoOptions("720p"), VideoOptions("1080p", trail=True)]
    exported = {"menu": tmp_path / "menu.mp4"}
    for name, options in (("plain", VideoOptions("720p")), ("overlays", VideoOptions("720p", keyframes=True, trail=True)),
                          ("1080p", VideoOptions("1080p")), ("viewport", VideoOptions("viewport"))):
        exported[name] = w.exports.export("mp4", tmp_path / f"{name}.mp4", options)
        assert exported[name] is not None, w.notifications
    sizes, first = {}, {}
    for name, path in exported.items():                 # read back by an independent reader
        reader = imageio_ffmpeg.read_frames(str(path))
        meta = next(reader)
        sizes[name] = tuple(meta["size"])
        first[name] = np.frombuffer(next(reader), np.uint8).reshape(sizes[name][1], sizes[name][0], 3)
        reader.close()
    vw, vh = w.viewport.image_size()
    assert sizes == {"menu": (1920, 1080), "plain": (1280, 720), "overlays": (1280, 720), "1080p": (1920, 1080),
                     "viewport": (vw + vw % 2, vh + vh % 2)}
    if shutil.which("ffprobe"):
        ffprobe = subprocess.run(["ffprobe", "-v", "error", "-select_streams", "v:0", "-show_entries",
                                "stream=width,height", "-of", "csv=p=0", str(exported["plain"])],
                               capture_output=True, text=True, check=True)
        assert ffprobe.stdout.strip() == "1280,720"
    # the ghost and the trail are in the video only when asked for; the view keeps its own afterwards
    assert np.abs(first["overlays"].astype(int) - first["plain"]).max() > 60
    assert probe.visible_ghosts(w.viewport) == 1


def test_without_opengl_the_fallback_view_keeps_the_editor_working(qtbot, tiny_ckpt, tmp_path, monkeypatch):
    import mofusion_gui.main_window as mw
    from mofusion_gui.views import FallbackViewport
    monkeypatch.setattr(mw, "create_viewport", lambda parent=None: FallbackViewport("no OpenGL (test)", parent))
    w = mw.MainWindow(checkpoint=tiny_ckpt, threads=1, settings=QSettings(str(tmp_path / "s.ini"),
                      QSettings.Format.IniFormat), autosave_dir=tmp_path / "autosave", offer_recovery=False)
    qtbot.addWidget(w)
    w.show()
    qtbot.waitUntil(lambda: w.model.skeleton is not None, timeout=WAIT_MS)
    generate(qtbot, w, length_s=1.0, steps=STEPS)
    w.model.current_frame = 12
    np.testing.assert_array_equal(w.viewport.pose, w.model.motion[12])
    assert w.exports.export("mp4", tmp_path / "x.mp4") is None
    assert "OpenGL" in w.notifications[-1][1]
    assert w.exports.export("npz", tmp_path / "x.npz") is not None
    w.close()


def test_warm_start_resample_and_bone_diagnostics(qtbot, window):
    w = window
    generate(qtbot, w)
    w.controls.warm_start.setChecked(True)
    w.controls.warm_strength.setValue(0.5)
    w.model.current_frame = 30
    pose = w.model.motion[30].copy()
    with qtbot.waitSignal(w.generation_applied, timeout=WAIT_MS) as blocker:
        w.editing.pin_keyframe()
    job = blocker.args[0].job
    assert job.edit is not None and job.warm_start and job.settings.warm_strength == 0.5
    assert blocker.args[0].n_steps == 2                       # half of the 4 steps run from the noised motion
    assert np.abs(w.model.motion[30] - pose).max() < 1e-5
    from core.editing.display import diagnostic_values
    for name in ("bone-length error", "foot skating"):
        w.model.set_diagnostic(name)               # View > Colour bones by: the viewport follows the model
        values, label = diagnostic_values(w.model)
        assert values is not None and values.shape == (21,) and label
        if w.viewport.can_render:
            assert probe.scalar_bar_titles(w.viewport) == [label]
    w.model.set_diagnostic("none")
    assert diagnostic_values(w.model) == (None, "")
    if w.viewport.can_render:
        assert probe.scalar_bar_titles(w.viewport) == []


def test_crashed_session_autosave_is_offered_and_restored(qtbot, tiny_ckpt, tmp_path, monkeypatch):
    import json
    import socket

    from PySide6.QtWidgets import QMessageBox

    import mofusion_gui.main_window as mw
    from core.project import AutosaveStore, Project
    from core.skeleton import SMPL22
    from core.testing import rest_pose
    motion = np.repeat(rest_pose()[None], 45, axis=0)
    motion[:, :, 0] += np.linspace(0, 1, 45)[:, None]
    store = AutosaveStore(tmp_path / "autosave")
    project = Project(motion=motion, fps=30.0, skeleton=SMPL22, settings={"steps": 4, "length_s": 1.5}, seed=3)
    store.write(project)
    # the session that wrote it is gone: its lock names a process that no longer exists
    (tmp_path / "autosave" / f"{project.id}.lock").write_text(json.dumps({"pid": 2**22 + 12345,
                                                                          "host": socket.gethostname()}))
    asked = []
    monkeypatch.setattr(QMessageBox, "question", lambda *a, **k: asked.append(a) or QMessageBox.StandardButton.Yes)
    w = mw.MainWindow(checkpoint=tiny_ckpt, threads=1, settings=QSettings(str(tmp_path / "s.ini"),
                      QSettings.Format.IniFormat), autosave_dir=tmp_path / "autosave", offer_recovery=True)
    qtbot.addWidget(w)
    w.show()
    qtbot.waitUntil(lambda: w.model.motion is not None, timeout=WAIT_MS)
    assert asked
    np.testing.assert_allclose(w.model.motion, motion, atol=1e-6)
    assert w.model.settings.sampling.seed == 3 and w.controls.seed.value() == 3
    w.close()


def test_missing_song_can_be_located(qtbot, window, click_wav, tmp_path, monkeypatch):
    import shutil

    from PySide6.QtWidgets import QFileDialog, QMessageBox
    w = window
    song = tmp_path / "song.wav"
    shutil.copy(click_wav, song)
    load_song(qtbot, w, song)
    generate(qtbot, w)
    path = tmp_path / "p.mofusion"
    assert w.projects.save_project_to(path)
    song.unlink()
    monkeypatch.setattr(QMessageBox, "question", lambda *a, **k: QMessageBox.StandardButton.Yes)
    monkeypatch.setattr(QFileDialog, "getOpenFileName", lambda *a, **k: (str(click_wav), ""))
    with w.waiter.event(w.model.audio_changed, timeout=WAIT_MS):
        assert w.projects.open_project(path)
    assert w.model.audio.path == str(click_wav)


def test_the_diffusers_samplers_run_after_the_view_has_drawn(qtbot, window):
    """DDIM, DDPM and UniPC import diffusers, which with a CUDA build of torch imports triton: once Mesa's software
    OpenGL had drawn the view, that import crashed the process (two LLVMs in it)."""
    w = window
    w.viewport.render_now()
    for sampler in ("ddim", "unipc"):
        result = generate(qtbot, w, sampler=sampler)
        assert result.job.settings.sampler == sampler and np.isfinite(result.positions).all()


def test_worker_throttles_previews_and_survives_hundreds_of_requests(qtbot, tiny_ckpt):
    import time

    from core.request_settings import RequestSettings
    from mofusion_gui.engine import PREVIEW_HZ
    from mofusion_gui.jobs import SampleJob
    from mofusion_gui.worker import InferenceService
    service = InferenceService(threads=1)
    try:
        with qtbot.waitSignal(service.checkpoint_loaded, timeout=WAIT_MS):
            service.load_checkpoint(tiny_ckpt)
        previews, results = [], []
        service.preview.connect(lambda *args: previews.append(args))
        service.finished.connect(results.append)
        t0 = time.monotonic()
        with qtbot.waitSignal(service.finished, timeout=WAIT_MS):
            service.submit(SampleJob(n_frames=32, settings=RequestSettings(steps=40, sampler="ddim", seed=1)))
        elapsed = time.monotonic() - t0
        assert 1 <= len(previews) <= elapsed * PREVIEW_HZ + 2
        assert previews[-1][2] == 39                     # the last step's preview always arrives
        assert results[0].positions.shape == (1, 32, 22, 3)
        results.clear()
        for seed in range(300):
            last = service.submit(SampleJob(n_frames=16, settings=RequestSettings(steps=2, seed=seed)))
        qtbot.waitUntil(lambda: len(results) == 1 and not service.busy, timeout=WAIT_MS)
        assert results[0].job_id == last and results[0].seed == 299
        assert service.findChildren(QThread) == [service.thread]
    finally:
        service.shutdown()
    assert service.thread.isFinished()


def test_importing_a_real_dance_makes_it_the_motion_to_edit(qtbot, window, shared_data):
    w = window
    path = shared_data / "motion" / "deepmimic" / "humanoid3d_dance_a.txt"
    if not path.is_file():
        pytest.skip(f"{path} is not in the shared data")
    assert w.songs.import_motion(path)
    m = w.model.motion
    assert m.ndim == 3 and m.shape[1] == 22 and len(m) > 30
    assert 0.5 < float(m[:, :, 1].max()) < 2.5                 # a person-sized body, metres, Y up
    w.undo_stack.undo()
    assert w.model.motion is None
    assert not w.songs.import_motion(shared_data / "music" / "loops_cc0" / "loop_amen.flac")
    assert w.notifications[-1][0] == "error"


def test_long_requests_stream_full_length_previews_window_by_window(qtbot, window, click_wav):
    w = window
    load_song(qtbot, w, click_wav)
    shapes, totals = [], []
    w.service.preview.connect(lambda _id, prev, i, total: (shapes.append(prev.shape), totals.append(total)))
    # 150 frames: beyond the two tiny windows of 64 that one pass takes (core.pipeline.ONE_PASS_WINDOWS)
    result = generate(qtbot, w, length_s=5.0)
    assert result.positions.shape == (1, 150, 22, 3)
    assert shapes and all(s == (1, 150, 22, 3) for s in shapes)
    assert totals[-1] > STEPS                            # steps of every window count
    assert w.indicators.progress.maximum() == totals[-1]
    assert w.attention_panel.n_steps > 0


def test_the_full_pass_control_reaches_the_request(qtbot, window):
    w = window
    w.controls.full_pass_every.setValue(3)          # a user's edit of the Sampler group
    assert w.model.settings.sampling.full_pass_every == 3
    result = generate(qtbot, w, steps=4)
    assert result.job.settings.full_pass_every == 3 and w.model.motion is not None
    w.controls.full_pass_every.setValue(1)
    assert generate(qtbot, w, steps=4).job.settings.full_pass_every == 1
