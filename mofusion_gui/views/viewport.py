"""The 3D skeleton view: a pyvista scene inside a ``pyvistaqt.QtInteractor``.

Render objects are made once (per skeleton topology) and every later frame only writes new
coordinates into their point arrays, so playback costs one buffer upload and one render. Renders
are coalesced: any number of setter calls within one turn of the Qt event loop produce a single
render, through a zero-interval single-shot timer.

The interactor needs a real OpenGL context (a desktop session, or Xvfb with Mesa); under
``QT_QPA_PLATFORM=offscreen`` there is none. ``opengl_probe.opengl_available`` probes that without
touching VTK, and ``fallback_viewport.create_viewport`` returns a ``FallbackViewport`` (a label saying
why) when the probe fails, with the same setter API so the app needs no special case.

Coordinates follow the motion convention: metres, Y up, the character facing +Z.
"""
from __future__ import annotations

import math
import os
from collections.abc import Sequence

os.environ.setdefault("QT_API", "pyside6")  # pyvistaqt goes through qtpy: keep it on our binding

import numpy as np
from PySide6.QtCore import Qt, QTimer, Signal
from PySide6.QtWidgets import QVBoxLayout, QWidget

from . import colors
from .joint_drag import JointDrag, joint_at, world_at
from .skeleton_geometry import as_pose, bone_side_rgb, line_cells, rest_pose, shadow_points
from .viewport_watch import ViewportWatch

CAMERA_PRESETS = ("front", "side", "top", "follow")
ANTI_ALIASING_MODES = (None, "fxaa")

# Qt platforms that give widgets no OpenGL context at all.

# Camera placement relative to the body centre, per preset (metres).
_PRESET_OFFSETS = {
    "front": np.array([0.0, 0.35, 4.6]),
    "side": np.array([4.6, 0.35, 0.0]),
    "top": np.array([0.0, 6.0, 0.0]),
    "follow": np.array([2.4, 1.1, 3.6]),
}
_PRESET_UP = {"front": (0.0, 1.0, 0.0), "side": (0.0, 1.0, 0.0), "top": (0.0, 0.0, -1.0),
              "follow": (0.0, 1.0, 0.0)}
_BODY_CENTRE_HEIGHT = 0.9  # where the camera looks when no pose is known yet
# Keeping the dancer in view: each new pose moves the camera's focus this share of the way to the body
# centre, never letting it lag further than this share of the body's radius; the distance fits the body
# (plus the lag and a margin) into the narrower field of view, so every joint is in the picture.
FOLLOW_GAIN = 0.25
MAX_LAG = 0.25
FRAME_MARGIN_M = 0.15
FRAME_SHRINK = 0.03        # the framed radius grows at once and shrinks by this share per pose


class SkeletonViewport(QWidget):
    """A 3D view of one skeleton pose with floor, shadow, root trail, ghost keyframes and diagnostics.

    The camera keeps the dancer in view (``auto_frame``, on by default, for every preset): it follows the
    body smoothly and backs off far enough that every joint is in the picture. Dragging a joint emits
    ``joint_dragged(joint, world_position)``.

    ``anti_aliasing``: ``None`` (default; multisampling halves the frame rate under Mesa) or ``"fxaa"``
    (a cheap post-process). Construct only where :func:`opengl_available` says yes.
    """

    joint_dragged = Signal(int, object)
    can_render = True
    reason = ""

    def __init__(self, parent: QWidget | None = None, *, anti_aliasing: str | None = None,
                 floor_size: float = 8.0, grid_spacing: float = 0.5,
                 bone_radius: float = 0.022, joint_radius: float = 0.034):
        super().__init__(parent)
        # A native window of its own: otherwise Qt composes the whole top-level window through OpenGL for
        # every frame of the 3D view (a QOpenGLWidget anywhere makes the window GL-composed), which cost
        # more than the 3D render itself under software OpenGL (42 -> 58 fps at 800x600, bench/gui.py).
        self.setAttribute(Qt.WidgetAttribute.WA_NativeWindow)
        import pyvista as pv
        from pyvistaqt import QtInteractor

        self._pv = pv
        # multi_samples=0: no MSAA; auto_update=False: we decide when to render.
        self._plotter = QtInteractor(self, multi_samples=0, auto_update=False)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addWidget(self._plotter.interactor)
        self._plotter.set_background(colors.BACKGROUND_BOTTOM, top=colors.BACKGROUND_TOP)
        # One headlight (it follows the camera, so the dancer is lit from wherever the view follows it):
        # under software OpenGL every light is paid per pixel, and pyvista's five-light kit cost 40% of the
        # frame rate (15-21 against 25-35 fps at 800x600 here).
        self._plotter.remove_all_lights()
        self._plotter.add_light(pv.Light(light_type="headlight", intensity=1.0))
        # Translucent objects here (shadow, ghosts) are flat and few: plain alpha blending draws them
        # right. VTK's default order-independent translucency adds full-screen passes that cost about a
        # third of the frame under software OpenGL.
        self._plotter.renderer.SetUseOIT(False)
        self._plotter.renderer.AddObserver("StartEvent", self._fit_widths)

        self._bone_radius = float(bone_radius)
        self._joint_radius = float(joint_radius)
        self._frames_rendered = 0
        self._closed = False
        self._render_timer = QTimer(self)
        self._render_timer.setSingleShot(True)
        self._render_timer.setInterval(0)
        self._render_timer.timeout.connect(self._render_pending)

        self._skeleton = None
        self._bones: tuple[tuple[int, int], ...] = ()
        self._pose: np.ndarray | None = None
        self._bones_mesh = None
        self._joints_mesh = None
        self._shadow_mesh = None
        self._bone_actor = None
        self._joint_actor = None
        self._shadow_actor = None
        self._fitted_for: tuple | None = None   # (pixels per metre) the widths were last fitted to
        self._ghosts: list[tuple[object, object]] = []  # (mesh, actor), a pool that only grows
        self._trail_mesh = None
        self._trail_actor = None
        self._diagnostic_label: str | None = None
        self._lut = pv.LookupTable(cmap=colors.DIAGNOSTIC_CMAP)
        self._camera_preset = "follow"
        self._auto_frame = True
        self._frame_radius: float | None = None
        self._floor_centre = np.zeros(2)
        self._floor_size = float(floor_size)
        self._floor_spacing = float(grid_spacing)
        self.drag_enabled = True
        self._anti_aliasing: str | None = None

        self._floor_mesh = pv.Plane(center=(0, 0, 0), direction=(0, 1, 0), i_size=1, j_size=1)
        self._grid_mesh = pv.PolyData()
        self.set_floor(floor_size, grid_spacing)
        self._plotter.add_mesh(self._floor_mesh, color=colors.FLOOR, specular=0.0, diffuse=0.45,
                               ambient=0.75, name="floor", pickable=False)
        self._plotter.add_mesh(self._grid_mesh, color=colors.FLOOR_GRID, line_width=1, lighting=False,
                               name="floor_grid", pickable=False)
        self.set_anti_aliasing(anti_aliasing)
        self._apply_preset(self._camera_preset)
        self._drag = JointDrag(self)
        self._plotter.interactor.installEventFilter(self._drag)

    # --- public state ----------------------------------------------------------------------
    @property
    def plotter(self):
        """The ``pyvistaqt.QtInteractor`` (for orbit/zoom/pan and screenshots)."""
        return self._plotter

    @property
    def frames_rendered(self) -> int:
        """Renders this view has performed (coalesced requests count once)."""
        return self._frames_rendered

    @property
    def bones_mesh(self):
        """The bones ``pyvista.PolyData`` (one point per joint, one line cell per bone); None before a skeleton
        (bench/gui.py waits on it for the first drawn frame)."""
        return self._bones_mesh

    @property
    def camera_preset(self) -> str:
        return self._camera_preset

    @property
    def anti_aliasing(self) -> str | None:
        return self._anti_aliasing

    @property
    def pose(self) -> np.ndarray | None:
        return None if self._pose is None else self._pose.copy()

    # --- scene construction ----------------------------------------------------------------
    def watch(self, model) -> None:
        """Follow ``model`` (a ``core.editing.EditorModel``): its skeleton, and the pose, ghosts, trail and bone
        colours it shows at its clock, whenever they change (:class:`~.viewport_watch.ViewportWatch`)."""
        self._watch = ViewportWatch(self, model)

    def set_skeleton(self, skeleton) -> None:
        """Build the skeleton's render objects (once; a new skeleton only changes their topology).

        ``skeleton``: a ``core.skeleton.Skeleton`` or anything with ``parents`` (and optionally
        ``joint_names``). The pose starts at the rest pose when ``rest_offsets`` is known.
        """
        pv = self._pv
        parents = tuple(int(p) for p in skeleton.parents)
        if not parents or parents[0] != -1:
            raise ValueError("the skeleton's first joint must be its root (parent -1)")
        bones = tuple((p, j) for j, p in enumerate(parents) if p >= 0)
        names = tuple(getattr(skeleton, "joint_names", ())) or None
        pose = rest_pose(skeleton, parents)
        cells = line_cells(bones)

        if self._bones_mesh is None:
            self._bones_mesh = pv.PolyData()
            self._joints_mesh = pv.PolyData()
            self._shadow_mesh = pv.PolyData()
        bm, jm, sm = self._bones_mesh, self._joints_mesh, self._shadow_mesh
        bm.points = pose.copy()
        bm.lines = cells
        for key in list(bm.cell_data.keys()):
            bm.cell_data.remove(key)
        bm.cell_data["side_rgb"] = bone_side_rgb(names, bones)
        bm.cell_data["diagnostic"] = np.zeros(len(bones))
        jm.SetPoints(bm.GetPoints())  # one coordinate buffer for bones and joints
        jm.verts = np.column_stack([np.ones(len(parents), np.int64), np.arange(len(parents))]).ravel()
        sm.points = shadow_points(pose)
        sm.lines = cells

        if self._bone_actor is None:
            # Bones are lines drawn as shaded tubes and joints are points drawn as shaded spheres by the
            # GPU (impostors): a new pose only rewrites the point coordinates; no tube or sphere
            # geometry is rebuilt per frame. Widths are in pixels, kept at the bodies' world size by
            # _fit_widths on every render.
            self._bone_actor = self._plotter.add_mesh(
                bm, scalars="side_rgb", rgb=True, render_lines_as_tubes=True, line_width=4, specular=0.3,
                name="bones", pickable=False, render=False, show_scalar_bar=False)
            self._joint_actor = self._plotter.add_mesh(
                jm, color=colors.JOINT, render_points_as_spheres=True, point_size=6, specular=0.4,
                name="joints", pickable=False, render=False)
            self._shadow_actor = self._plotter.add_mesh(sm, color=colors.SHADOW, opacity=colors.SHADOW_OPACITY,
                                                        line_width=7, lighting=False, name="shadow",
                                                        pickable=False, render=False)
        self._skeleton = skeleton
        self._bones = bones
        self._pose = pose
        for mesh, _ in self._ghosts:  # pooled ghosts take the new topology too
            mesh.points = pose.copy()
            mesh.lines = cells
        self.set_ghosts([])
        self._show_side_colours()
        self._apply_preset(self._camera_preset)
        self.render()

    def _fit_widths(self, *_event) -> None:
        """Keep the impostor tubes and spheres at their world size (pixels per metre at the focal point).

        Runs at the start of every render of the scene, interactive orbits and zooms included."""
        if self._bone_actor is None:
            return
        cam = self._plotter.renderer.GetActiveCamera()
        height = self._plotter.ren_win.GetSize()[1]
        if cam.GetParallelProjection():
            visible = 2.0 * cam.GetParallelScale()
        else:
            visible = 2.0 * cam.GetDistance() * math.tan(math.radians(cam.GetViewAngle()) / 2.0)
        ppm = height / max(visible, 1e-6)
        if self._fitted_for is not None and abs(ppm - self._fitted_for) <= 0.01 * self._fitted_for:
            return
        self._fitted_for = ppm
        self._bone_actor.prop.line_width = max(1.0, 2.0 * self._bone_radius * ppm)
        self._joint_actor.prop.point_size = max(1.0, 2.0 * self._joint_radius * ppm)

    def set_floor(self, size: float = 8.0, spacing: float = 0.5, center: tuple[float, float] = (0.0, 0.0)) -> None:
        """Floor plane ``size`` metres square around ``center`` (x, z), with grid lines every ``spacing`` m."""
        if not (size > 0 and spacing > 0):
            raise ValueError(f"floor size and grid spacing must be positive, got {size} and {spacing}")
        pv = self._pv
        cx, cz = float(center[0]), float(center[1])
        self._floor_mesh.copy_from(pv.Plane(center=(cx, -0.002, cz), direction=(0, 1, 0),
                                            i_size=size, j_size=size))
        half = size / 2.0
        ticks = np.arange(-half, half + 1e-9, spacing)
        segs = []
        for t in ticks:
            segs.append(((cx + t, 0.0, cz - half), (cx + t, 0.0, cz + half)))
            segs.append(((cx - half, 0.0, cz + t), (cx + half, 0.0, cz + t)))
        pts = np.array(segs, dtype=np.float64).reshape(-1, 3)
        cells = np.column_stack([np.full(len(segs), 2), np.arange(0, len(pts), 2),
                                 np.arange(1, len(pts), 2)]).ravel()
        self._grid_mesh.copy_from(pv.PolyData(pts, lines=cells))
        self._floor_centre = np.array([cx, cz])
        self._floor_size, self._floor_spacing = float(size), float(spacing)
        self.render()

    # --- per-frame updates -----------------------------------------------------------------
    def _require_skeleton(self, what: str) -> None:
        if self._bones_mesh is None:
            raise RuntimeError(f"call set_skeleton before {what}")

    def set_pose(self, pose) -> None:
        """Show ``pose`` ``(J, 3)``: writes into the existing meshes, then requests a render."""
        self._require_skeleton("set_pose")
        p = as_pose(pose, len(self._bones) + 1)
        self._bones_mesh.points[:] = p
        self._bones_mesh.GetPoints().Modified()  # the joints glyph shares these points
        self._shadow_mesh.points[:] = shadow_points(p)
        self._pose = p
        if self._auto_frame:
            self._frame(p, snap=self._frame_radius is None)
        self.render()

    def set_trail(self, root_xyz) -> None:
        """Draw the root's path ``(N, 3)`` as a polyline, or hide it with ``None``."""
        pv = self._pv
        if root_xyz is None:
            if self._trail_actor is not None:
                self._trail_actor.SetVisibility(False)
                self.render()
            return
        pts = np.asarray(root_xyz, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 2:
            raise ValueError(f"the root trail must be an (N, 3) array with N >= 2, got shape {pts.shape}")
        if not np.isfinite(pts).all():
            raise ValueError("the root trail contains NaN or infinite coordinates")
        line = pv.lines_from_points(pts)
        if self._trail_mesh is None:
            self._trail_mesh = pv.PolyData()
            self._trail_mesh.copy_from(line)
            self._trail_actor = self._plotter.add_mesh(self._trail_mesh, color=colors.TRAIL, line_width=3,
                                                       lighting=False, name="trail", pickable=False)
        else:
            self._trail_mesh.copy_from(line)
        self._trail_actor.SetVisibility(True)
        self.render()

    def set_ghosts(self, poses: Sequence) -> None:
        """Faint skeletons for pinned keyframes; actors come from a pool that is reused, never rebuilt."""
        poses = list(poses) if poses is not None else []
        if poses:
            self._require_skeleton("set_ghosts")
        n_joints = len(self._bones) + 1
        checked = [as_pose(p, n_joints, f"ghost pose {i}") for i, p in enumerate(poses)]
        while len(self._ghosts) < len(checked):
            mesh = self._pv.PolyData(checked[len(self._ghosts)].copy(), lines=line_cells(self._bones))
            actor = self._plotter.add_mesh(mesh, color=colors.GHOST, opacity=colors.GHOST_OPACITY,
                                           line_width=5, render_lines_as_tubes=True,
                                           name=f"ghost_{len(self._ghosts)}", pickable=False)
            self._ghosts.append((mesh, actor))
        changed = False
        for i, (mesh, actor) in enumerate(self._ghosts):
            if i < len(checked):
                pts = mesh.points
                if not np.array_equal(pts, checked[i]):     # a pinned pose stays put: no upload per frame
                    pts[:] = checked[i]
                    mesh.GetPoints().Modified()
                    changed = True
                if not actor.GetVisibility():
                    actor.SetVisibility(True)
                    changed = True
            elif actor.GetVisibility():
                actor.SetVisibility(False)
                changed = True
        if changed:
            self.render()

    # --- bone diagnostics ------------------------------------------------------------------
    def set_bone_scalars(self, values, label: str = "", clim: tuple[float, float] | None = None) -> None:
        """Colour bones by a per-bone diagnostic (``(n_bones,)``) with a colour bar, or ``None`` to reset."""
        self._require_skeleton("set_bone_scalars")
        if values is None:
            self._show_side_colours()
            self.render()
            return
        v = np.asarray(values, dtype=np.float64)
        if v.shape != (len(self._bones),):
            raise ValueError(f"bone scalars must have shape ({len(self._bones)},), one per bone, got {v.shape}")
        if not np.isfinite(v).all():
            raise ValueError("bone scalars contain NaN or infinite values")
        if clim is None:
            lo, hi = float(v.min()), float(v.max())
            if hi <= lo:
                hi = lo + 1.0
        else:
            lo, hi = float(clim[0]), float(clim[1])
            if not hi > lo:
                raise ValueError(f"colour limits must be increasing, got {clim}")
        self._bones_mesh.cell_data["diagnostic"][:] = v
        self._bones_mesh.Modified()
        self._lut.scalar_range = (lo, hi)
        m = self._bone_actor.mapper
        m.SetScalarModeToUseCellFieldData()
        m.SelectColorArray("diagnostic")
        m.SetColorModeToMapScalars()
        m.lookup_table = self._lut
        m.SetUseLookupTableScalarRange(False)
        m.SetScalarRange(lo, hi)
        m.ScalarVisibilityOn()
        title = label or "diagnostic"
        if self._diagnostic_label != title:
            self._remove_scalar_bar()
            self._plotter.add_scalar_bar(title=title, mapper=m, n_labels=4, fmt="%.3g", vertical=True,
                                         position_x=0.78, position_y=0.1, width=0.08, height=0.6,
                                         title_font_size=14, label_font_size=12, color=colors.AXIS)
            self._diagnostic_label = title
        self.render()

    def _remove_scalar_bar(self) -> None:
        if self._diagnostic_label is not None:
            if self._diagnostic_label in self._plotter.scalar_bars:
                self._plotter.remove_scalar_bar(self._diagnostic_label, render=False)
            self._diagnostic_label = None

    def _show_side_colours(self) -> None:
        self._remove_scalar_bar()
        m = self._bone_actor.mapper
        m.SetScalarModeToUseCellFieldData()
        m.SelectColorArray("side_rgb")
        m.SetColorModeToDirectScalars()
        m.ScalarVisibilityOn()

    # --- camera ----------------------------------------------------------------------------
    @property
    def auto_frame(self) -> bool:
        return self._auto_frame

    def set_auto_frame(self, on: bool) -> None:
        """Keep the dancer in view (default), or leave the camera where the preset or the user put it."""
        self._auto_frame = bool(on)
        if on:
            self.reframe()

    def set_camera_preset(self, name: str) -> None:
        """Look from the ``"front"``, the ``"side"``, the ``"top"`` or three-quarters (``"follow"``); with
        ``auto_frame`` the camera then keeps the dancer in view from that side."""
        if name not in CAMERA_PRESETS:
            raise ValueError(f"unknown camera preset {name!r}; choose one of {', '.join(CAMERA_PRESETS)}")
        self._camera_preset = name
        self._apply_preset(name)
        self.render()

    def reframe(self) -> None:
        """Frame the current pose at once (a new motion, a restored project, the start of an export)."""
        self._frame_radius = None
        if self._pose is not None and self._auto_frame:
            self._frame(self._pose, snap=True)
        self.render()

    def _body_centre(self) -> np.ndarray:
        if self._pose is None:
            return np.array([0.0, _BODY_CENTRE_HEIGHT, 0.0])
        lo, hi = self._pose[:, 1].min(), self._pose[:, 1].max()
        root = self._pose[0]
        return np.array([root[0], max(0.45, 0.5 * float(lo + hi)), root[2]])

    def _apply_preset(self, name: str) -> None:
        cam = self._plotter.camera
        focal = self._body_centre()
        cam.focal_point = tuple(focal)
        cam.position = tuple(focal + _PRESET_OFFSETS[name])
        cam.up = _PRESET_UP[name]
        self._frame_radius = None
        if self._pose is not None and self._auto_frame:
            self._frame(self._pose, snap=True)
        self._plotter.renderer.ResetCameraClippingRange()

    def _frame(self, pose: np.ndarray, snap: bool) -> None:
        """Aim at the body (smoothly unless ``snap``) from the current direction, far enough to see all of it."""
        cam = self._plotter.camera
        lo, hi = pose.min(axis=0), pose.max(axis=0)
        centre = np.array([pose[0, 0], max(0.45, 0.5 * float(lo[1] + hi[1])), pose[0, 2]])
        radius = float(np.max(np.linalg.norm(pose - centre, axis=1))) + FRAME_MARGIN_M
        old_focal = np.asarray(cam.GetFocalPoint(), dtype=np.float64)
        direction = np.asarray(cam.GetPosition(), dtype=np.float64) - old_focal
        norm = float(np.linalg.norm(direction))
        direction = direction / norm if norm > 1e-9 else _PRESET_OFFSETS["follow"] / np.linalg.norm(_PRESET_OFFSETS["follow"])
        if snap or self._frame_radius is None:
            focal, self._frame_radius = centre, radius
        else:
            focal = old_focal + FOLLOW_GAIN * (centre - old_focal)
            lag = centre - focal
            d = float(np.linalg.norm(lag))
            if d > MAX_LAG * radius:
                focal = centre - lag * (MAX_LAG * radius / d)
            self._frame_radius = max(radius, self._frame_radius + FRAME_SHRINK * (radius - self._frame_radius))
        r = self._frame_radius + float(np.linalg.norm(centre - focal))
        w, h = self._plotter.ren_win.GetSize()
        half_v = math.radians(cam.GetViewAngle()) / 2.0
        half_h = math.atan(math.tan(half_v) * max(w, 1) / max(h, 1))
        dist = r / math.sin(min(half_v, half_h))
        # VTK's own setters: pyvista's reset the clipping range on each (three bounds passes over every actor
        # per frame, where one is needed)
        cam.SetFocalPoint(*focal)
        cam.SetPosition(*(focal + direction * dist))
        self._plotter.renderer.ResetCameraClippingRange()
        c = self._floor_centre
        if max(abs(focal[0] - c[0]), abs(focal[2] - c[1])) > 0.5 * self._floor_size - 2.0:
            step = self._floor_spacing
            self.set_floor(self._floor_size, step, (round(focal[0] / step) * step, round(focal[2] / step) * step))

    def camera_state(self) -> tuple:
        cam = self._plotter.camera
        return (tuple(cam.position), tuple(cam.focal_point), tuple(cam.up), self._frame_radius)

    def set_camera_state(self, state: tuple) -> None:
        cam = self._plotter.camera
        cam.position, cam.focal_point, cam.up, self._frame_radius = state
        self._plotter.renderer.ResetCameraClippingRange()
        self.render()

    def project(self, points) -> np.ndarray:
        """World points ``(n, 3)`` -> pixel positions ``(n, 2)`` in the rendered image (x right, y down)."""
        ren = self._plotter.renderer
        h = self._plotter.ren_win.GetSize()[1]
        out = []
        for p in np.asarray(points, dtype=np.float64).reshape(-1, 3):
            ren.SetWorldPoint(float(p[0]), float(p[1]), float(p[2]), 1.0)
            ren.WorldToDisplay()
            x, y, _ = ren.GetDisplayPoint()
            out.append((x, h - 1.0 - y))
        return np.asarray(out)

    def image_size(self) -> tuple[int, int]:
        """``(width, height)`` of the rendered image in pixels."""
        w, h = self._plotter.ren_win.GetSize()
        return int(w), int(h)

    def rendering_at(self, size: tuple[int, int] | None):
        """A context in which frames (framing, screenshots) are ``(width, height)`` pixels, whatever the
        widget's size (VTK renders into its own framebuffer: 1080p works on a smaller screen); None: as shown."""
        return self._plotter.window_size_context(None if size is None else (int(size[0]), int(size[1])))

    # --- joint dragging (the picking itself: joint_drag.py) ---------------------------------
    def joint_at(self, x: float, y: float) -> tuple[int, float] | None:
        """The joint drawn within ``PICK_PIXELS`` of widget point ``(x, y)``, and its depth, or None."""
        return None if self._pose is None or self._bones_mesh is None else joint_at(self._plotter, self._pose, x, y)

    def world_at(self, x: float, y: float, depth: float) -> np.ndarray:
        """The world point under widget point ``(x, y)`` at display ``depth`` (the dragged joint's)."""
        return world_at(self._plotter, x, y, depth)

    def show_dragged(self, joint: int, position: np.ndarray) -> None:
        """Draw ``joint`` at ``position`` while it is dragged; the camera holds still under the pointer."""
        pose = self._pose.copy()
        pose[joint] = position
        frame = self._auto_frame
        self._auto_frame = False
        try:
            self.set_pose(pose)
        finally:
            self._auto_frame = frame

    # --- rendering -------------------------------------------------------------------------
    def set_anti_aliasing(self, mode: str | None) -> None:
        """``None`` (off, the default) or ``"fxaa"``; MSAA is not offered (half the frame rate under Mesa)."""
        if mode not in ANTI_ALIASING_MODES:
            raise ValueError(f"anti-aliasing must be None or 'fxaa', got {mode!r}")
        if mode == "fxaa":
            self._plotter.enable_anti_aliasing("fxaa")
        else:
            self._plotter.disable_anti_aliasing()
        self._anti_aliasing = mode
        self.render()

    def render(self) -> None:
        """Ask for a render; all requests within one event-loop turn become one render."""
        if not self._closed and not self._render_timer.isActive():
            self._render_timer.start()

    def render_now(self) -> None:
        """Render synchronously (screenshots, benchmarks); cancels a pending coalesced render."""
        self._render_timer.stop()
        self._render_pending()

    def _render_pending(self) -> None:
        if self._closed:
            return
        self._plotter.render()
        self._frames_rendered += 1

    def screenshot(self) -> np.ndarray:
        """The current frame as an ``(H, W, 3)`` uint8 array."""
        self.render_now()
        return np.asarray(self._plotter.screenshot(return_img=True))

    def shutdown(self) -> None:
        """Release the VTK render window (idempotent); the view is dead afterwards."""
        if self._closed:
            return
        self._closed = True
        self._render_timer.stop()
        self._plotter.close()

    def closeEvent(self, event) -> None:  # noqa: N802 (Qt naming)
        self.shutdown()
        super().closeEvent(event)
