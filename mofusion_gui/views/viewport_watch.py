"""How a 3D view follows the editing model: :class:`ViewportWatch`, which both viewports' ``watch`` use.

Nothing poses the view from outside: it draws what ``core.editing.display`` says the model shows at its clock
(``shown``: the motion, the sampling preview, a live take's frame or a video's frame; ``trail``; the bones'
``diagnostic_values``) whenever the model says one of them changed. Whoever steps the clock (the display
controller, for playback, a live take and a video export) only changes the model.
"""
from __future__ import annotations

from core.editing.display import diagnostic_values, shown, trail


class ViewportWatch:
    """Connects ``model``'s events (a ``core.editing.EditorModel``) to ``view``'s setters (a
    ``views.viewport_protocol.Viewport``). The camera snaps to the dancer at the first pose after a new
    skeleton, a reframe request (a project opened) and a live take starting or ending."""

    def __init__(self, view, model):
        self.view = view
        self.model = model
        self._reframe = True            # the first pose, a new skeleton: the camera finds the dancer
        self._live = False              # a live take's frame is shown
        md = model
        md.skeleton_announced.connect(self._on_skeleton_announced)
        md.checkpoint_changed.connect(self._on_checkpoint)
        md.motion_changed.connect(self._on_motion)
        md.rendering_changed.connect(self._on_rendering)
        md.live_pose_changed.connect(self._on_live)
        md.diagnostic_changed.connect(self.show_diagnostic)
        md.reframe_requested.connect(self._on_reframe)
        for event in (md.preview_changed, md.pins_changed, md.playhead_changed, md.subframe_changed):
            event.connect(self.show_pose)

    # --- what changed ---------------------------------------------------------------------------------
    def _on_skeleton_announced(self, skeleton) -> None:
        if self.model.skeleton is None:           # the checkpoint's own skeleton is drawn when it has loaded
            self.view.set_skeleton(skeleton)

    def _on_checkpoint(self) -> None:
        self.view.set_skeleton(self.model.skeleton)
        self._reframe = True
        self._on_motion()

    def _on_motion(self) -> None:
        self.show_trail()
        self.show_diagnostic()
        self.show_pose()

    def _on_rendering(self) -> None:
        self.show_trail()
        self.show_pose()

    def _on_live(self) -> None:
        live = self.model.live_pose is not None
        if live != self._live:
            self._live = live
            self._reframe = True                  # the take's dancer, or the motion's again: find it at once
            self.show_trail()
        self.show_pose()

    def _on_reframe(self) -> None:
        self._reframe = True
        self.show_pose()

    # --- what is drawn -------------------------------------------------------------------------------
    def show_pose(self, *_args) -> None:
        s = shown(self.model)
        if s is None:
            return
        v = self.view
        v.set_pose(s.pose)
        if self._reframe:
            self._reframe = False
            v.reframe()
        v.set_ghosts(s.ghosts)

    def show_trail(self) -> None:
        self.view.set_trail(trail(self.model))

    def show_diagnostic(self) -> None:
        if self.model.skeleton is None:
            return
        values, label = diagnostic_values(self.model)
        self.view.set_bone_scalars(values, label)
