"""SkeletonViewport: render objects made once and updated in place, pooled ghosts, cameras, diagnostics."""
from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import viewport_probe as probe

from core.skeleton import SMPL22
from mofusion_gui.views import FallbackViewport, SkeletonViewport, colors, opengl_available

pytestmark = pytest.mark.gui


@pytest.fixture
def viewport(qtbot):
    ok, reason = opengl_available()
    if not ok:
        pytest.skip(reason)
    vp = SkeletonViewport()
    qtbot.addWidget(vp)
    vp.resize(480, 360)
    vp.show()
    qtbot.waitExposed(vp)
    vp.set_skeleton(SMPL22)
    qtbot.waitUntil(lambda: vp.frames_rendered > 0)
    yield vp
    vp.shutdown()


def _moved(pose, dx=0.0, dz=0.0, dy=0.0):
    return np.asarray(pose) + np.array([dx, dy, dz])


def test_rest_pose_stands_on_the_floor(viewport):
    pose = viewport.pose
    assert pose.shape == (22, 3)
    assert pose[:, 1].min() == pytest.approx(0.0)
    assert pose[:, 1].max() > 1.3  # a person-sized body, Y up


def test_set_pose_writes_into_the_same_meshes(viewport, qtbot):
    mesh, joints, shadow = (probe.mesh(viewport, n) for n in ("bones", "joints", "shadow"))
    vtk_points = mesh.GetPoints()
    actor = probe.actor(viewport, "bones")
    n_actors = len(viewport.plotter.renderer.actors)
    pose = _moved(viewport.pose, dx=0.7, dz=-0.4)

    viewport.set_pose(pose)

    assert probe.mesh(viewport, "bones") is mesh and probe.actor(viewport, "bones") is actor
    assert mesh.GetPoints() is vtk_points
    np.testing.assert_allclose(mesh.points, pose, atol=1e-6)
    np.testing.assert_allclose(joints.points, pose, atol=1e-6)  # shares the coordinates
    np.testing.assert_allclose(shadow.points[:, [0, 2]], pose[:, [0, 2]], atol=1e-6)
    assert np.all(shadow.points[:, 1] < 0.01)
    assert len(viewport.plotter.renderer.actors) == n_actors
    # what the bone mapper draws really follows the new coordinates
    viewport.render_now()
    xmin, xmax = probe.actor(viewport, "bones").mapper.GetInput().GetBounds()[:2]
    assert xmin > pose[:, 0].min() - 0.05 and xmax < pose[:, 0].max() + 0.05


def test_impostor_bones_and_joints_keep_their_world_size(viewport):
    """Bones are lines drawn as tubes, joints points drawn as spheres (no per-frame geometry); their pixel
    widths follow the camera, so a zoom keeps them the same size relative to the body."""
    bones, joints = probe.actor(viewport, "bones").prop, viewport.plotter.renderer.actors["joints"].prop
    assert bones.render_lines_as_tubes and joints.render_points_as_spheres
    assert probe.mesh(viewport, "joints").n_cells == probe.mesh(viewport, "joints").n_points == 22
    viewport.render_now()
    far_bone, far_joint = bones.line_width, joints.point_size
    assert far_joint > far_bone > 1.0
    cam = viewport.plotter.camera
    focal, pos = np.asarray(cam.focal_point), np.asarray(cam.position)
    cam.position = tuple(focal + 0.5 * (pos - focal))          # twice as close
    viewport.render_now()
    assert bones.line_width == pytest.approx(2 * far_bone, rel=0.02)
    assert joints.point_size == pytest.approx(2 * far_joint, rel=0.02)


def test_many_set_pose_calls_coalesce_into_one_render(viewport, qtbot):
    qtbot.wait(20)
    before = viewport.frames_rendered
    base = viewport.pose
    for i in range(25):
        viewport.set_pose(_moved(base, dx=0.01 * i))
    assert viewport.frames_rendered == before  # nothing rendered synchronously
    qtbot.waitUntil(lambda: viewport.frames_rendered == before + 1)
    qtbot.wait(30)
    assert viewport.frames_rendered == before + 1


def test_ghost_pool_reuses_actors(viewport):
    rest = viewport.pose
    viewport.set_ghosts([_moved(rest, dx=d) for d in (-1.0, 1.0, 2.0)])
    pool = probe.ghost_actors(viewport)
    n_actors = len(viewport.plotter.renderer.actors)
    assert len(pool) == 3 and all(a.GetVisibility() for a in pool)

    viewport.set_ghosts([_moved(rest, dx=0.5)])
    assert probe.visible_ghosts(viewport) == 1
    assert [bool(a.GetVisibility()) for a in probe.ghost_actors(viewport)] == [True, False, False]

    ghosts = [_moved(rest, dz=d) for d in (1.0, 2.0, 3.0)]
    viewport.set_ghosts(ghosts)
    assert all(a is b for a, b in zip(probe.ghost_actors(viewport), pool, strict=True))
    assert len(viewport.plotter.renderer.actors) == n_actors
    np.testing.assert_allclose(pool[2].mapper.dataset.points, ghosts[2], atol=1e-6)

    viewport.set_ghosts([])
    assert probe.visible_ghosts(viewport) == 0 and not any(a.GetVisibility() for a in pool)


def test_camera_presets_place_the_camera(viewport):
    centre = viewport.pose[0]
    positions = {}
    for name in ("front", "side", "top"):
        viewport.set_camera_preset(name)
        positions[name] = np.array(viewport.plotter.camera.position) - centre
        assert viewport.camera_preset == name
    assert positions["front"][2] > 3 and abs(positions["front"][0]) < 1e-6  # in front: +Z
    assert positions["side"][0] > 3 and abs(positions["side"][2]) < 1e-6    # at the left side: +X
    assert positions["top"][1] > 4                                           # above: +Y
    assert len({tuple(np.round(p, 3)) for p in positions.values()}) == 3
    with pytest.raises(ValueError, match="unknown camera preset"):
        viewport.set_camera_preset("isometric")


def test_auto_framing_keeps_every_joint_in_the_picture_as_the_dancer_travels(viewport):
    assert viewport.auto_frame and viewport.camera_preset == "follow"        # the defaults
    rest = viewport.pose
    cam = viewport.plotter.camera
    w, h = viewport.image_size()
    focal_steps = []
    for preset in ("follow", "front", "top"):
        viewport.set_camera_preset(preset)
        for i in range(90):                            # 9 m across the floor, a jump, arms up now and then
            pose = _moved(rest, dx=0.1 * i, dz=-0.05 * i, dy=0.4 * (i % 30 == 10))
            if i % 20 == 5:
                pose[20:22, 1] += 0.8
            before = np.array(cam.focal_point)
            viewport.set_pose(pose)
            viewport.render_now()
            focal_steps.append(np.linalg.norm(np.array(cam.focal_point) - before))
            px = viewport.project(pose)
            assert (px[:, 0] >= 0).all() and (px[:, 0] < w).all(), (preset, i, px)
            assert (px[:, 1] >= 0).all() and (px[:, 1] < h).all(), (preset, i, px)
    assert max(focal_steps[1:90]) < 0.35               # it glides after the dancer (who jumps 0.4 m)
    viewport.set_auto_frame(False)
    before = np.array(cam.position)
    viewport.set_pose(_moved(rest, dx=3.0))
    np.testing.assert_allclose(np.array(cam.position), before)  # off: the camera stays where it is


def test_bone_scalars_colour_the_bones_with_a_colour_bar(viewport):
    n_bones = len(SMPL22.bones)
    side = probe.bone_rgba(viewport)
    left = [i for i, (_, c) in enumerate(SMPL22.bones) if SMPL22.joint_names[c].startswith("left_")]
    assert tuple(side[left[0], :3]) == colors.rgb255(colors.BONE_LEFT)

    values = np.linspace(0.0, 0.05, n_bones)
    viewport.set_bone_scalars(values, "bone-length error (m)", clim=(0.0, 0.05))
    rgba = probe.bone_rgba(viewport)
    lut = probe.actor(viewport, "bones").mapper.lookup_table
    np.testing.assert_allclose(rgba[0, :3], np.array(lut.map_value(0.0)[:3]) * 255, atol=2)
    np.testing.assert_allclose(rgba[-1, :3], np.array(lut.map_value(0.05)[:3]) * 255, atol=2)
    assert not np.array_equal(rgba[0], rgba[-1])
    assert "bone-length error (m)" in viewport.plotter.scalar_bars
    assert probe.actor(viewport, "bones").mapper.GetScalarRange() == pytest.approx((0.0, 0.05))

    viewport.set_bone_scalars(None)
    assert not probe.scalar_bar_titles(viewport) and len(viewport.plotter.scalar_bars) == 0
    np.testing.assert_array_equal(probe.bone_rgba(viewport), side)
    with pytest.raises(ValueError, match="one per bone"):
        viewport.set_bone_scalars(np.zeros(n_bones + 1))


def test_trail_and_bad_input(viewport):
    t = np.linspace(0, 2 * np.pi, 90)
    trail = np.column_stack([np.cos(t), np.full_like(t, 0.9), np.sin(t)])
    viewport.set_trail(trail)
    assert probe.mesh(viewport, "trail").n_points == 90
    np.testing.assert_allclose(probe.mesh(viewport, "trail").points, trail, atol=1e-6)
    viewport.set_trail(trail[:10])
    assert probe.mesh(viewport, "trail").n_points == 10
    viewport.set_trail(None)
    assert not viewport.plotter.actors["trail"].GetVisibility()
    with pytest.raises(ValueError, match=r"shape \(22, 3\)"):
        viewport.set_pose(np.zeros((24, 3)))
    with pytest.raises(ValueError, match="NaN"):
        viewport.set_pose(np.full((22, 3), np.nan))


def test_anti_aliasing_off_by_default_fxaa_on_request(viewport):
    assert viewport.anti_aliasing is None
    assert viewport.plotter.render_window.GetMultiSamples() == 0
    assert not viewport.plotter.renderer.GetUseFXAA()
    viewport.set_anti_aliasing("fxaa")
    assert viewport.plotter.renderer.GetUseFXAA() and viewport.anti_aliasing == "fxaa"
    viewport.set_anti_aliasing(None)
    assert not viewport.plotter.renderer.GetUseFXAA()
    with pytest.raises(ValueError, match="anti-aliasing"):
        viewport.set_anti_aliasing("msaa")


def test_fallback_when_qt_has_no_opengl():
    """Under the offscreen platform the probe says no, and create_viewport returns the explaining label."""
    code = textwrap.dedent("""
        from PySide6.QtWidgets import QApplication
        app = QApplication([])
        from mofusion_gui.views import create_viewport, opengl_available, FallbackViewport
        ok, reason = opengl_available()
        view = create_viewport()
        assert not ok and isinstance(view, FallbackViewport), (ok, reason)
        assert reason in view.text()
        view.set_pose([[0, 0, 0]] * 22)
        print(reason)
    """)
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60,
                         cwd=os.path.dirname(os.path.dirname(os.path.dirname(__file__))))
    assert out.returncode == 0, out.stderr
    assert "offscreen" in out.stdout and "Xvfb" in out.stdout


def test_fallback_viewport_keeps_the_setter_api(qtbot):
    view = FallbackViewport("no OpenGL here")
    qtbot.addWidget(view)
    view.set_skeleton(SMPL22)
    view.set_pose(np.zeros((22, 3)))
    view.set_camera_preset("top")
    assert view.camera_preset == "top" and view.pose.shape == (22, 3)
    assert "no OpenGL here" in view.text() and view.frames_rendered == 0
    for name in ("set_trail", "set_ghosts", "set_bone_scalars", "set_floor", "render", "set_anti_aliasing"):
        assert callable(getattr(view, name)) and hasattr(SkeletonViewport, name)


def test_screenshot_returns_the_current_frame(viewport):
    before = viewport.frames_rendered
    img = viewport.screenshot()
    assert img.ndim == 3 and img.shape[2] in (3, 4) and img.dtype == np.uint8
    assert img.shape[:2] == tuple(viewport.plotter.window_size[::-1])
    assert viewport.frames_rendered == before + 1
    assert img[..., :3].std() > 5  # not a blank frame


def _protocol_members() -> list[str]:
    from mofusion_gui.views.viewport_protocol import Viewport
    return sorted({n for n in vars(Viewport) if not n.startswith("_")} | set(Viewport.__annotations__))


def test_both_viewports_meet_the_viewport_protocol(qtbot):
    """The window, the controllers and the export ask a view only what :class:`Viewport` declares: both
    classes have all of it, so nobody asks which one it holds."""
    from core.editing.model import CheckpointInfo, EditorModel
    from mofusion_gui.views.viewport_protocol import Viewport
    members = _protocol_members()
    assert {"watch", "screenshot", "camera_state", "image_size", "can_render", "joint_dragged"} <= set(members)
    for cls in (SkeletonViewport, FallbackViewport):
        assert [m for m in members if not hasattr(cls, m)] == [], cls.__name__
    view = FallbackViewport("no OpenGL here")
    qtbot.addWidget(view)
    assert isinstance(view, Viewport) and not view.can_render and SkeletonViewport.can_render
    assert view.image_size() == (0, 0) and view.camera_state() is None
    with view.rendering_at((1280, 720)), pytest.raises(RuntimeError, match="no OpenGL here"):
        view.screenshot()
    md = EditorModel()
    view.watch(md)
    view.set_pose(np.zeros((22, 3)))
    md.set_checkpoint(CheckpointInfo(path=None, skeleton=SMPL22, fps=30.0, card=None, window=240, has_music=True,
                                     has_text=False))
    assert view.pose is None          # the new skeleton drawn (the fallback forgets the old pose)
