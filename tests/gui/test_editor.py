"""The editor as a user meets it: the dancer in the picture, exports of what is shown (checked by bvhio and by
Blender), a window that fits the screen, local pin edits, the whole-dance heatmap, direct manipulation,
styles, write faults and a clean exit on SIGTERM. Through the real window under Xvfb."""
from __future__ import annotations

import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pytestqt")
from gui_helpers import EventWaiter, write_clicks  # noqa: E402
from PySide6.QtCore import QPoint, QSettings, Qt  # noqa: E402

from core.testing import rest_pose  # noqa: E402

pytestmark = pytest.mark.gui

WAIT_MS = 60000
ROOT = Path(__file__).resolve().parents[2]


def make_window(qtbot, tmp_path, checkpoint, **kw):
    from mofusion_gui.main_window import MainWindow
    w = MainWindow(checkpoint=checkpoint, threads=1, settings=QSettings(str(tmp_path / "settings.ini"),
                   QSettings.Format.IniFormat), autosave_dir=tmp_path / "autosave", offer_recovery=False, **kw)
    qtbot.addWidget(w)
    w.show()
    qtbot.waitUntil(lambda: w.model.skeleton is not None, timeout=WAIT_MS)
    w.model.set_settings(w.model.settings.replaced(length_s=2.0, steps=4))
    return w


@pytest.fixture
def window(qtbot, tiny_ckpt, tmp_path, monkeypatch):
    monkeypatch.setenv("MOFUSION_AUTOSAVE_DIR", str(tmp_path / "autosave"))
    w = make_window(qtbot, tmp_path, tiny_ckpt)
    yield w
    w.close()


def generate(qtbot, w, **settings):
    w.model.set_settings(w.model.settings.replaced(**settings))
    with qtbot.waitSignal(w.generation_applied, timeout=WAIT_MS) as blocker:
        w.act_generate.trigger()
    return blocker.args[0]


def load_song(qtbot, w, path):
    with EventWaiter(qtbot).event(w.model.audio_changed, timeout=WAIT_MS):
        w.songs.open_audio(path)


def travelling_dance(tmp_path, n=75, metres=6.0):
    """A rest pose walked ``metres`` across the floor with a bob and raised arms: an NPZ to import."""
    from core.io.npz import save_motion_npz
    from core.skeleton import SMPL22
    m = np.repeat(rest_pose()[None], n, axis=0).astype(np.float64)
    t = np.linspace(0.0, 1.0, n)
    m[:, :, 0] += metres * t[:, None]
    m[:, :, 2] -= 0.5 * metres * t[:, None] ** 2
    m[:, :, 1] += 0.15 * np.abs(np.sin(6 * np.pi * t))[:, None]
    return save_motion_npz(tmp_path / "walk.npz", m.astype(np.float32), 30.0, SMPL22)


def inside(vp, pose) -> bool:
    w, h = vp.image_size()
    px = vp.project(pose)
    return bool((px[:, 0] >= 0).all() and (px[:, 0] < w).all() and (px[:, 1] >= 0).all() and (px[:, 1] < h).all())


# --- the dancer stays in the picture ----------------------------------------------------------------
def test_every_frame_of_an_exported_video_shows_the_whole_dancer(qtbot, window, click_wav_6s, tmp_path):
    from core.io.video import probe_video
    w = window
    vp = w.viewport
    if not hasattr(vp, "screenshot"):
        pytest.skip(f"no OpenGL here: {vp.reason}")
    load_song(qtbot, w, click_wav_6s)
    assert w.songs.import_motion(travelling_dance(tmp_path))
    vp.set_camera_preset("front")                 # a preset chosen by the user keeps framing too
    outside = []
    shot = vp.screenshot

    def checked_screenshot():
        img = shot()
        h, wd = img.shape[:2]
        px = vp.project(vp.pose)
        if not ((px[:, 0] >= 0).all() and (px[:, 0] < wd).all() and (px[:, 1] >= 0).all() and (px[:, 1] < h).all()):
            outside.append(px)
        return img
    vp.screenshot = checked_screenshot
    try:
        out = w.exports.export("mp4", tmp_path / "walk.mp4")
    finally:
        del vp.screenshot
    assert out is not None, w.notifications
    assert probe_video(out)["n_frames"] == 75
    assert not outside, f"{len(outside)} frames had joints outside the picture"


def test_a_restored_project_shows_the_dancer_at_once(qtbot, window, tmp_path):
    w = window
    if not w.viewport.can_render:
        pytest.skip("no OpenGL here")
    assert w.songs.import_motion(travelling_dance(tmp_path, metres=9.0))
    w.display.seek(2.4)                            # far from where the dance started
    path = tmp_path / "walk.mofusion"
    assert w.projects.save_project_to(path)
    w.display.seek(0.0)
    w.viewport.set_camera_preset("side")
    assert w.projects.open_project(path)
    w.viewport.render_now()
    assert inside(w.viewport, w.model.motion[w.model.current_frame])
    w.display.seek(2.4)
    w.viewport.render_now()
    assert inside(w.viewport, w.model.motion[w.model.current_frame])


def test_generate_pressed_before_the_model_has_loaded_runs_once_it_has(qtbot, tiny_ckpt, tmp_path):
    from mofusion_gui.main_window import MainWindow
    w = MainWindow(checkpoint=tiny_ckpt, threads=1, settings=QSettings(str(tmp_path / "s.ini"),
                   QSettings.Format.IniFormat), autosave_dir=tmp_path / "autosave", offer_recovery=False)
    qtbot.addWidget(w)
    w.show()
    try:
        assert w.model.skeleton is None
        w.model.set_settings(w.model.settings.replaced(length_s=1.0, steps=2))
        with qtbot.waitSignal(w.generation_applied, timeout=WAIT_MS):
            w.act_generate.trigger()                  # Ctrl+Return at once, as a user does
        assert w.model.n_frames == 30
        assert not [t for level, t in w.notifications if level != "info"]
    finally:
        w.close()


# --- exports are what is shown ----------------------------------------------------------------------
def test_bvh_export_of_a_generated_dance_plays_back_the_shown_motion_in_bvhio_and_blender(qtbot, tmp_path,
                                                                                           click_wav_6s):
    """The bundled model's dance through the real window: bvhio's and Blender's forward kinematics of the
    exported BVH equal the positions the viewport shows, within 1 mm."""
    bvhio = pytest.importorskip("bvhio")
    from core.pipeline import demo_checkpoint
    if not (demo_checkpoint() / "config.json").exists():
        pytest.skip("the bundled demo model is not here")
    w = make_window(qtbot, tmp_path, demo_checkpoint())
    try:
        load_song(qtbot, w, click_wav_6s)
        generate(qtbot, w, length_s=3.0, steps=4)
        shown = []
        for f in range(w.model.n_frames):
            w.display.seek(f / w.model.fps)
            shown.append(np.array(w.viewport.pose, dtype=np.float64))
        shown = np.stack(shown)
        np.testing.assert_allclose(shown, w.model.motion, atol=1e-6)
        out = w.exports.export("bvh", tmp_path / "dance.bvh")
        npz = w.exports.export("npz", tmp_path / "dance.npz")
        assert out is not None and npz is not None, w.notifications
    finally:
        w.close()
    from core.io.npz import load_motion_npz
    from core.skeleton import SMPL22
    np.testing.assert_allclose(load_motion_npz(npz)[0], shown, atol=1e-6)
    root = bvhio.readAsHierarchy(str(out))
    layout = root.layout()
    index = [SMPL22.joint_names.index(j.Name) for j, _, _ in layout]
    first, last = root.getKeyframeRange()
    read = np.zeros_like(shown)
    for f in range(first, last + 1):
        root.loadPose(f)
        for (joint, _, _), i in zip(layout, index, strict=True):
            read[f - first, i] = list(joint.PositionWorld)
    err_mm = 1000 * np.linalg.norm(read - shown, axis=-1)
    assert err_mm.max() < 1.0, f"bvhio differs from the shown motion by {err_mm.max():.3f} mm"

    blender = shutil.which("blender")
    if blender is None:
        pytest.skip("Blender is not installed (apt-get install blender): the Blender import check did not run")
    data = tmp_path / "blender.json"
    done = subprocess.run([blender, "-b", "--factory-startup", "--python", str(ROOT / "tests/gui/blender/read_bvh.py"),
                           "--", str(out), str(data)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0 and data.is_file(), done.stdout[-2000:] + done.stderr[-2000:]
    frames = json.loads(data.read_text())["frames"]
    heads = np.array([[fr[n] for n in SMPL22.joint_names] for fr in frames])
    ours = np.stack([heads[..., 0], heads[..., 2], -heads[..., 1]], -1)     # Blender is Z up, we are Y up
    assert ours.shape == shown.shape
    err_mm = 1000 * np.linalg.norm(ours - shown, axis=-1)
    assert err_mm.max() < 1.0, f"Blender's import differs from the shown motion by {err_mm.max():.3f} mm"


# --- a window that fits the screen --------------------------------------------------------------------
FIT_SCRIPT = """
import json, sys
from PySide6.QtCore import QSettings, QTimer
from PySide6.QtWidgets import QApplication
app = QApplication(sys.argv[:1])
from mofusion_gui.main_window import MainWindow
w = MainWindow(checkpoint=sys.argv[1], threads=1, autosave_dir=sys.argv[2] + "/autosave",
               settings=QSettings(sys.argv[2] + "/s.ini", QSettings.Format.IniFormat), offer_recovery=False)
w.show()
def report():
    if w.model.skeleton is None:
        QTimer.singleShot(50, report)
        return
    app.processEvents()
    r = lambda g: [g.x(), g.y(), g.width(), g.height()]
    inner = lambda wid: r(wid.geometry().translated(wid.mapTo(w, wid.rect().topLeft()) - wid.geometry().topLeft()))
    print("GEOMETRY " + json.dumps({
        "screen": r(w.screen().availableGeometry()), "frame": r(w.frameGeometry()), "window": r(w.geometry()),
        "docks": {d.objectName(): [d.isVisible()] + inner(d) for d in (w.controls, w.attention_dock, w.metrics_dock)
                  if not d.visibleRegion().isEmpty()},
        "tabbed": [d.objectName() for d in (w.attention_dock, w.metrics_dock)
                   if d.visibleRegion().isEmpty() and w.tabifiedDockWidgets(d)],
        "status": inner(w.statusBar()), "timeline": inner(w.timeline), "viewport": inner(w.viewport)}), flush=True)
    w.close()
    app.quit()
QTimer.singleShot(50, report)
sys.exit(app.exec())
"""


@pytest.mark.parametrize("size", [(1280, 720), (1366, 768), (1920, 1080)])
def test_the_window_opens_within_the_screen_and_everything_is_on_it(tiny_ckpt, tmp_path, size):
    xvfb = shutil.which("xvfb-run")
    if xvfb is None:
        pytest.skip("xvfb-run is not installed: a screen of a chosen size cannot be made")
    env = {**os.environ, "MOFUSION_THREADS": "1", "PYTHONPATH": str(ROOT)}
    env.pop("DISPLAY", None)
    done = subprocess.run([xvfb, "-a", "-s", f"-screen 0 {size[0]}x{size[1]}x24", sys.executable, "-c", FIT_SCRIPT,
                           str(tiny_ckpt), str(tmp_path)], capture_output=True, text=True, env=env, timeout=240)
    line = next((ln for ln in done.stdout.splitlines() if ln.startswith("GEOMETRY ")), None)
    assert line is not None, done.stdout[-1000:] + done.stderr[-3000:]
    g = json.loads(line[len("GEOMETRY "):])
    sx, sy, sw, sh = g["screen"]
    x, y, fw, fh = g["frame"]
    assert sx <= x and sy <= y and x + fw <= sx + sw and y + fh <= sy + sh, g
    _, _, ww, wh = g["window"]
    assert len(g["docks"]) + len(g["tabbed"]) == 3, g                # every dock is shown, or one tab away
    for name, (visible, dx, dy, dw, dh) in g["docks"].items():
        assert visible and dx >= 0 and dy >= 0 and dx + dw <= ww and dy + dh <= wh, (name, g)
    for name in ("status", "timeline", "viewport"):
        dx, dy, dw, dh = g[name]
        assert dx >= 0 and dy >= 0 and dx + dw <= ww and dy + dh <= wh, (name, g)
    assert g["timeline"][3] >= 100 and g["viewport"][2] >= 400 and g["viewport"][3] >= 300, g
    # the right-hand docks get the width fit_to_screen gives them (at least 240 px): the timeline's legend on one
    # unbreakable line held them at 177 px at 1280x720, the Metrics' values cut off at the screen's edge
    right = [dims for name, dims in g["docks"].items() if name != "controls_dock"]
    assert right and all(dw >= 240 for _, _, _, dw, _ in right), g


# --- edits cost what they change ----------------------------------------------------------------------
def test_a_pin_edit_on_a_long_dance_redraws_only_the_frames_around_it(qtbot, window, click_wav_6s):
    w = window
    load_song(qtbot, w, click_wav_6s)
    generate(qtbot, w, length_s=6.0)               # 180 frames: windowed generation on the tiny model
    before = np.array(w.model.motion, copy=True)
    w.display.seek(3.0)
    with qtbot.waitSignal(w.generation_applied, timeout=WAIT_MS) as blocker:
        w.act_pin.trigger()
    result = blocker.args[0]
    assert result.job.edit is not None and result.regions
    after = w.model.motion
    changed = np.zeros(len(after), bool)
    for a, b in result.regions:
        changed[a:b] = True
    assert changed[90] and not changed.all()
    np.testing.assert_array_equal(after[~changed], before[~changed])          # bit for bit
    np.testing.assert_allclose(after[90], before[90], rtol=2e-7, atol=1e-5)   # the keyframe holds
    # asking for everything redraws everything
    w.act_regenerate_all.trigger()
    assert w.model.settings.regenerate_all
    w.display.seek(1.0)
    with qtbot.waitSignal(w.generation_applied, timeout=WAIT_MS) as blocker:
        w.act_pin.trigger()
    assert blocker.args[0].job.edit is None


# --- projects and restores: their own song, framed on their dance -------------------------------------
def crashed_autosave(folder: Path, song: Path, label: str, project_path: str | None = None):
    """An autosave of a 1.5 s dance on ``song`` whose session was killed (its lock names a process that no
    longer exists), as the session named it (``label``)."""
    from core.project import AudioRef, AutosaveStore, Project, file_sha256
    from core.skeleton import SMPL22
    motion = np.repeat(rest_pose()[None], 45, axis=0)
    motion[:, :, 0] += np.linspace(0, 1, 45)[:, None]
    project = Project(motion=motion, fps=30.0, skeleton=SMPL22, settings={"steps": 4, "length_s": 1.5}, seed=3,
                      audio=AudioRef(str(song), file_sha256(song), 6.0))
    AutosaveStore(folder).write(project, label, project_path)
    lock = folder / f"{project.id}.lock"
    lock.write_text(json.dumps({**json.loads(lock.read_text()), "pid": 2**22 + 12345}))
    return project


def answer(monkeypatch, replies: dict):
    """Answer QMessageBox.question by its title; returns the (title, text, default button) asked."""
    from PySide6.QtWidgets import QMessageBox
    asked = []
    monkeypatch.setattr(QMessageBox, "question", lambda _parent, title, text, *a, **k:
                        asked.append((title, text, a[1] if len(a) > 1 else k.get("defaultButton")))
                        or replies[title])
    return asked


def test_a_restore_brings_back_the_projects_own_song_not_the_one_loaded(qtbot, tiny_ckpt, click_wav_6s, tmp_path,
                                                                         monkeypatch):
    from PySide6.QtWidgets import QMessageBox

    from core.project import file_sha256, load_project
    crashed_autosave(tmp_path / "autosave", click_wav_6s, "dance.mofusion", str(tmp_path / "dance.mofusion"))
    w = make_window(qtbot, tmp_path, tiny_ckpt)
    load_song(qtbot, w, write_clicks(tmp_path / "other.wav", 3.0, every=0.4))   # the song a launch opens
    asked = answer(monkeypatch, {"Restore unsaved work?": QMessageBox.StandardButton.Yes})
    heard = []
    w.model.audio_changed.connect(lambda: heard.append(w.model.audio and w.model.audio.path))
    w.autosave.offer_recovery()
    [(_, text, default)] = asked
    assert text.startswith("MoFusion Studio did not close cleanly: unsaved work on dance.mofusion from 20")
    assert default == QMessageBox.StandardButton.Yes                   # Enter restores
    assert w.model.motion is not None and w.model.audio is None      # the other song is let go at once
    assert w.windowTitle().endswith("dance.mofusion") and not w.undo_stack.is_clean    # restored, not saved
    while_loading = tmp_path / "while_loading.mofusion"
    assert w.projects.save_project_to(while_loading)                   # a save meanwhile keeps the project's song
    assert load_project(while_loading).audio.sha256 == file_sha256(click_wav_6s)
    qtbot.waitUntil(lambda: w.model.audio is not None, timeout=WAIT_MS)
    assert heard == [None, str(click_wav_6s)]
    # the timeline shows the 1.5 s dance, as for a new dance, not the whole 6 s song
    assert w.timeline.duration == pytest.approx(6.0, abs=0.01)
    assert w.timeline.visible_range() == pytest.approx((0.0, 1.5 * 1.05), abs=0.02)
    w.close()


def test_a_restore_whose_song_is_gone_names_it_and_keeps_it_in_the_project(qtbot, tiny_ckpt, click_wav_6s, tmp_path,
                                                                            monkeypatch):
    from PySide6.QtWidgets import QMessageBox

    from core.project import load_project
    gone = tmp_path / "gone.wav"
    shutil.copy(click_wav_6s, gone)
    crashed_autosave(tmp_path / "autosave", gone, "an untitled 1.5 s dance to gone.wav")
    gone.unlink()
    w = make_window(qtbot, tmp_path, tiny_ckpt)
    decoded = []
    w.service.audio_loaded.connect(lambda job, _audio: decoded.append(job))
    late = w.songs.open_audio(write_clicks(tmp_path / "other.wav", 3.0, every=0.4))   # still decoding at the restore
    asked = answer(monkeypatch, {"Restore unsaved work?": QMessageBox.StandardButton.Yes,
                                 "Song not found": QMessageBox.StandardButton.No})
    w.autosave.offer_recovery()
    assert [t for t, _, _ in asked] == ["Restore unsaved work?", "Song not found"]
    assert str(gone) in asked[1][1] and str(gone) in w.notifications[-1][1]
    assert w.controls.audio_label.text() == "gone.wav (missing)"
    qtbot.waitUntil(lambda: late in decoded, timeout=WAIT_MS)
    assert w.model.audio is None                                     # the other song, loaded late, is dropped
    assert w.projects.save_project_to(tmp_path / "p.mofusion")
    assert load_project(tmp_path / "p.mofusion").missing_audio == str(gone)
    w.close()


def test_opening_a_project_frames_the_timeline_on_its_dance(qtbot, window, click_wav_6s, tmp_path):
    w = window
    load_song(qtbot, w, click_wav_6s)
    generate(qtbot, w, length_s=2.0)
    assert w.projects.save_project_to(tmp_path / "p.mofusion")
    w.timeline.show_all()                          # the user looks at the whole 6 s song
    with EventWaiter(qtbot).event(w.model.audio_changed, timeout=WAIT_MS):
        assert w.projects.open_project(tmp_path / "p.mofusion")
    assert w.timeline.visible_range() == pytest.approx((0.0, 2.0 * 1.05), abs=0.02)


def test_a_new_dance_fills_the_timeline_and_an_edit_keeps_the_users_zoom(qtbot, window, click_wav_6s):
    w = window
    load_song(qtbot, w, click_wav_6s)                 # 6 s song, 2 s dance: the whole song would show it as a third
    generate(qtbot, w, length_s=2.0)
    x0, x1 = w.timeline.visible_range()
    assert x0 == pytest.approx(0.0, abs=1e-6) and x1 == pytest.approx(2.0 * 1.05, abs=0.02)
    (h0, h1), _ = w.attention_panel.plot_item.getViewBox().viewRange()
    assert (h0, h1) == pytest.approx((x0, x1), abs=0.05)     # the heatmap follows the timeline
    w.timeline.set_visible_range(0.5, 1.5)
    w.display.seek(1.0)
    with qtbot.waitSignal(w.generation_applied, timeout=WAIT_MS):
        w.act_pin.trigger()                        # an edit of the same dance
    assert w.timeline.visible_range() == pytest.approx((0.5, 1.5), abs=1e-6)
    generate(qtbot, w, length_s=4.0)               # a new, longer dance is framed again
    assert w.timeline.visible_range()[1] == pytest.approx(4.0 * 1.05, abs=0.02)


def test_the_heatmap_covers_the_whole_dance_and_follows_the_playhead(qtbot, window, click_wav_6s):
    w = window
    load_song(qtbot, w, click_wav_6s)
    generate(qtbot, w, length_s=6.0)
    panel = w.attention_panel
    assert panel.n_windows > 1
    att = w.model.attention
    covered = np.zeros(w.model.n_frames, bool)
    for win in att["windows"]:
        covered[win["start_frame"]:win["start_frame"] + win["n_frames"]] = True
    assert covered.all()
    # zooming the timeline zooms the heatmap's time axis
    w.timeline.set_visible_range(2.0, 3.0)
    qtbot.wait(20)
    (x0, x1), _ = panel.plot_item.getViewBox().viewRange()
    assert x0 == pytest.approx(2.0, abs=0.05) and x1 == pytest.approx(3.0, abs=0.05)
    w.display.seek(0.2)
    first = panel.score_text()
    w.display.seek(5.8)
    assert panel.playhead.value() == pytest.approx(5.8, abs=0.04)
    assert "window" in first and panel.score_text() != first


# --- direct manipulation, beats, bars, styles ---------------------------------------------------------
def test_dragging_a_joint_pins_it_there_and_the_dance_follows(qtbot, window, tmp_path):
    from PySide6.QtTest import QTest
    w = window
    vp = w.viewport
    if not hasattr(vp, "joint_at"):
        pytest.skip("no OpenGL here")
    assert w.songs.import_motion(travelling_dance(tmp_path, metres=1.0))
    w.display.seek(1.0)
    vp.render_now()
    f = w.model.current_frame
    hand = w.model.skeleton.index("right_wrist")
    hand_before, hand_root = w.model.motion[f, hand].copy(), w.model.motion[f, 0].copy()
    px = vp.project(w.model.motion[f, hand:hand + 1])[0]
    ratio = vp.plotter.interactor.devicePixelRatioF()
    start = QPoint(int(round(px[0] / ratio)), int(round(px[1] / ratio)))
    widget = vp.plotter.interactor
    camera = vp.camera_state()
    with qtbot.waitSignal(w.generation_applied, timeout=WAIT_MS) as blocker:
        QTest.mousePress(widget, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier, start)
        QTest.mouseMove(widget, start + QPoint(0, -40))
        QTest.mouseRelease(widget, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier, start + QPoint(0, -40))
        # the drag did not orbit the camera: it still looks from the same direction
        look = np.subtract(vp.camera_state()[0], vp.camera_state()[1])
        np.testing.assert_allclose(look / np.linalg.norm(look),
                                   np.subtract(camera[0], camera[1]) / np.linalg.norm(np.subtract(camera[0], camera[1])),
                                   atol=1e-3)
    pins = w.model.pins.joint_pins
    assert len(pins) == 1 and pins[0].joints == (hand,) and pins[0].start == f
    assert blocker.args[0].job.edit is not None
    assert pins[0].values[0, 0][1] > hand_before[1] + 0.05     # dragged up on screen: higher in the world
    np.testing.assert_allclose(pins[0].root[0], hand_root)      # held relative to the root of that frame


def test_keyframes_snap_to_beats_and_the_timeline_rerolls_a_bar(qtbot, window, click_wav_6s):
    w = window
    load_song(qtbot, w, click_wav_6s)
    generate(qtbot, w, length_s=4.0)
    w.controls.live_resample.setChecked(False)
    w.act_snap.trigger()
    assert w.model.settings.snap_to_beats
    beats = np.round(w.model.audio.beats * w.model.fps).astype(int)
    w.display.seek(22 / 30)
    w.act_pin.trigger()
    key = w.model.pins.keyframes[-1]
    assert key in beats and abs(key - 22) <= np.min(np.abs(beats - 22)) + 0
    before = np.array(w.model.motion, copy=True)
    menu = w.timeline_menu_at(2.1, None)
    reroll = next(a for a in menu.actions() if a.text().startswith("Re-roll this bar"))
    with qtbot.waitSignal(w.generation_applied, timeout=WAIT_MS) as blocker:
        reroll.trigger()
    assert blocker.args[0].job.purpose == "reroll"
    a, b = w.display.bar_at(2.1)
    bar = w.model.tempo.beats_per_bar                                    # the song's meter (3 or 4 beats)
    assert a <= 2.1 < b and b - a == pytest.approx(0.5 * bar, abs=0.1)    # its beats at 120 bpm
    fa, fb = round(a * 30), round(b * 30)
    m = w.model.motion
    assert np.abs(m[fa + 8:fb - 8] - before[fa + 8:fb - 8]).max() > 1e-3
    np.testing.assert_array_equal(m[:max(0, fa - 8)], before[:max(0, fa - 8)])
    np.testing.assert_array_equal(m[fb + 8:], before[fb + 8:])


def test_a_model_with_styles_offers_them_and_one_without_hides_the_choice(qtbot, window, tmp_path):
    from core.io.checkpoint import load_checkpoint, save_checkpoint
    w = window
    assert not w.controls.style.isVisibleTo(w)
    state, config, card = load_checkpoint(w.model.checkpoint_path)
    config = dict(config)
    config["conditioning"] = {**config.get("conditioning", {}), "styles": ["a waltz", "a tango"]}
    styled = save_checkpoint(tmp_path / "styled", state, config, card_markdown=card or "")
    with EventWaiter(qtbot).event(w.model.checkpoint_changed, timeout=WAIT_MS):
        w.generation.open_checkpoint(styled, show_card=False)
    box = w.controls.style
    assert box.isVisibleTo(w) and [box.itemText(i) for i in range(box.count())][1:] == ["a waltz", "a tango"]
    box.setCurrentIndex(2)
    w.controls.text.setText("with big arms")
    w.controls.text.editingFinished.emit()
    job = w.generation.job(30, "generate", "test")
    assert job.text == "a tango, with big arms"


# --- faults ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EROFS])
def test_a_full_or_read_only_disk_keeps_the_previous_files_and_says_so(qtbot, window, click_wav_6s, tmp_path,
                                                                     monkeypatch, code):
    import core.io.atomic as atomic
    w = window
    load_song(qtbot, w, click_wav_6s)
    generate(qtbot, w)
    targets = {"project": tmp_path / "p.mofusion", "bvh": tmp_path / "d.bvh", "npz": tmp_path / "d.npz",
               "png": tmp_path / "a.png"}
    assert w.projects.save_project_to(targets["project"])
    for kind in ("bvh", "npz"):
        assert w.exports.export(kind, targets[kind]) is not None
    targets["png"].write_bytes(b"an older picture")
    old = {k: p.read_bytes() for k, p in targets.items()}
    generate(qtbot, w, seed=5)
    auto = w.autosave.autosave()
    assert auto is not None
    old_auto = auto.read_bytes()

    real_replace = os.replace

    def failing_replace(src, dst, *a, **k):
        raise OSError(code, os.strerror(code), str(dst))
    monkeypatch.setattr(atomic.os, "replace", failing_replace)
    assert not w.projects.save_project_to(targets["project"])
    assert w.notifications[-1][0] == "error" and "p.mofusion" in w.notifications[-1][1]
    assert w.autosave.autosave() is None and w.notifications[-1][0] == "warning"
    for kind in ("bvh", "npz", "png", "mp4"):
        path = targets.get(kind, tmp_path / "v.mp4")
        if kind == "mp4" and not w.viewport.can_render:
            continue
        assert w.exports.export(kind, path) is None, kind
        assert w.notifications[-1][0] == "error" and path.name in w.notifications[-1][1]
    monkeypatch.setattr(atomic.os, "replace", real_replace)
    for k, p in targets.items():
        assert p.read_bytes() == old[k], k
    assert auto.read_bytes() == old_auto
    assert not (tmp_path / "v.mp4").exists()
    assert not [f for f in tmp_path.iterdir() if f.name.startswith(".")]     # no temporary file left


def test_a_song_deleted_while_playing_and_a_checkpoint_folder_removed_after_loading(qtbot, tiny_ckpt, click_wav_6s,
                                                                                    tmp_path, monkeypatch):
    import sounddevice as sd
    monkeypatch.setattr(sd, "query_devices", lambda *a, **k: (_ for _ in ()).throw(sd.PortAudioError("none")))
    ckpt = tmp_path / "model"
    shutil.copytree(tiny_ckpt, ckpt)
    song = tmp_path / "song.wav"
    shutil.copy(click_wav_6s, song)
    w = make_window(qtbot, tmp_path, ckpt)
    try:
        shutil.rmtree(ckpt)                        # the model lives in memory: the editor goes on
        load_song(qtbot, w, song)
        generate(qtbot, w)
        w.display.seek(0.0)
        w.act_play.trigger()
        song.unlink()                              # decoded already: playback goes on
        qtbot.waitUntil(lambda: w.model.current_frame > 5, timeout=10000)
        assert w.playback.playing
        w.act_play.trigger()
        assert w.exports.export("mp4", tmp_path / "x.mp4") is None
        assert "song.wav" in w.notifications[-1][1] and "moved or deleted" in w.notifications[-1][1]
        assert w.projects.save_project_to(tmp_path / "p.mofusion")
        generate(qtbot, w, seed=3)
        assert w.exports.export("npz", tmp_path / "x.npz") is not None
    finally:
        w.close()


# --- a clean exit on SIGTERM ----------------------------------------------------------------------------
def sigterm_when(tiny_ckpt, tmp_path, done: str) -> tuple[str, int, str]:
    """Run the window in a process of its own, offered recovery and restoring whatever it is offered, until
    the Python condition ``done`` (on ``w``) holds; then SIGTERM it. Returns (its line, exit code, stderr)."""
    script = textwrap.dedent(f"""
        import sys
        from PySide6.QtCore import QSettings, QTimer
        from PySide6.QtWidgets import QApplication, QMessageBox
        app = QApplication(sys.argv[:1])
        QMessageBox.question = lambda *a, **k: QMessageBox.StandardButton.Yes     # the user restores
        from mofusion_gui.app import close_on_signals
        from mofusion_gui.main_window import MainWindow
        w = MainWindow(checkpoint={str(tiny_ckpt)!r}, threads=1, autosave_dir={str(tmp_path / 'autosave')!r},
                       settings=QSettings({str(tmp_path / 's.ini')!r}, QSettings.Format.IniFormat))
        close_on_signals(app, w)
        w.show()
        def ready():
            if w.model.skeleton is not None and not w.service.busy and w.generation.results_applied == 0 \\
                    and w.model.motion is None:
                w.model.set_settings(w.model.settings.replaced(length_s=1.0, steps=2))
                w.generation.generate()
            if not ({done}):
                QTimer.singleShot(50, ready)
                return
            print("READY", flush=True)
        QTimer.singleShot(50, ready)
        sys.exit(app.exec())
    """)
    env = {**os.environ, "MOFUSION_THREADS": "1", "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env, cwd=ROOT)
    try:
        line = proc.stdout.readline()
        if line.startswith("READY"):
            proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return line, proc.returncode, err[-2000:]


def test_sigterm_after_saving_closes_like_quit_and_the_next_launch_offers_nothing(tiny_ckpt, tmp_path):
    from core.project import AutosaveStore
    line, rc, err = sigterm_when(tiny_ckpt, tmp_path, "w.generation.results_applied and w.autosave.autosave() and "
                                 f"w.projects.save_project_to({str(tmp_path / 'p.mofusion')!r})")
    assert line.startswith("READY") and rc == 0, line + err
    autosave = tmp_path / "autosave"
    assert AutosaveStore(autosave).pending() == []                 # nothing to restore next time
    assert not list(autosave.glob("*.mofusion")) and not list(autosave.glob("*.lock"))


def test_sigterm_after_a_restore_keeps_the_work_and_the_next_launch_says_what_it_is(qtbot, tiny_ckpt, click_wav_6s,
                                                                                    tmp_path, monkeypatch):
    from PySide6.QtWidgets import QMessageBox

    from core.project import AutosaveStore
    crashed_autosave(tmp_path / "autosave", click_wav_6s, "dance.mofusion", str(tmp_path / "dance.mofusion"))
    line, rc, err = sigterm_when(tiny_ckpt, tmp_path, "w.model.motion is not None and w.model.audio is not None")
    assert line.startswith("READY") and rc == 0, line + err
    [entry] = AutosaveStore(tmp_path / "autosave").pending()       # the restored work is still unsaved: kept
    assert entry.kept and entry.label == "dance.mofusion"
    asked = answer(monkeypatch, {"Restore unsaved work?": QMessageBox.StandardButton.Ignore})
    w = make_window(qtbot, tmp_path, tiny_ckpt)
    w.autosave.offer_recovery()
    [(_, text, _)] = asked
    assert text.startswith("Unsaved work on dance.mofusion from 20") and "was kept when MoFusion Studio closed" in text
    assert "did not close cleanly" not in text
    w.close()


def test_after_the_recovery_question_the_window_has_the_keyboard_again(qtbot, tiny_ckpt, click_wav_6s, tmp_path):
    """The question is a real dialog here, answered by a key press: the shortcuts (Ctrl+Return) work at once."""
    from PySide6.QtCore import QTimer
    from PySide6.QtWidgets import QApplication, QMessageBox
    crashed_autosave(tmp_path / "autosave", click_wav_6s, "dance.mofusion", str(tmp_path / "dance.mofusion"))
    w = make_window(qtbot, tmp_path, tiny_ckpt)
    w.activateWindow()
    qtbot.waitUntil(w.isActiveWindow, timeout=WAIT_MS)
    seen = []

    def discard():
        box = QApplication.activeModalWidget()
        if not isinstance(box, QMessageBox):
            QTimer.singleShot(50, discard)
            return
        seen.append(box.windowTitle())
        box.button(QMessageBox.StandardButton.Discard).click()
    QTimer.singleShot(50, discard)
    w.autosave.offer_recovery()
    assert seen == ["Restore unsaved work?"]
    qtbot.waitUntil(w.isActiveWindow, timeout=3000)
    assert QApplication.focusWidget() is not None and QApplication.focusWidget().window() is w
    w.close()
