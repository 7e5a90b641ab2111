"""The editor window: it builds the views, the docks, the menus and the controllers, and wires them.

Data flows one way: user actions go to a controller (generation, songs, projects, autosave, exports, editing,
display, live), which changes the Qt-free :class:`core.editing.model.EditorModel` through an undo command or
submits a worker job; the views subscribe to the model's events (``watch``): the viewport, the timeline, the
controls, the metrics, the attention panel, the status bar's indicators and the live panel. The display controller
steps the one clock (the model's playhead) for playback, a live take and a video export. Each controller is handed
the model, the undo stack, the service and what it needs beyond them (no view it would push into); only this window
knows them all. The views never see the worker, and the worker never sees a widget (it hands over numpy copies
through queued signals).
"""
from __future__ import annotations

import logging
from pathlib import Path

from PySide6.QtCore import QSettings, Qt, QTimer
from PySide6.QtGui import QAction, QActionGroup
from PySide6.QtWidgets import (
    QDialog,
    QDialogButtonBox,
    QDockWidget,
    QFrame,
    QMainWindow,
    QMenu,
    QScrollArea,
    QSplitter,
    QTextBrowser,
    QVBoxLayout,
    QWidget,
)

from core.editing.display import DIAGNOSTICS
from core.editing.model import EditorModel
from core.editing.undo import UndoStack

from .controllers.autosave import AutosaveController
from .controllers.display import SPEEDS, DisplayController
from .controllers.editing import EditingController
from .controllers.exports import ExportController
from .controllers.generation import GenerationController
from .controllers.live import LiveController
from .controllers.projects import ProjectsController
from .controllers.recent import RecentFiles
from .controllers.songs import SongsController
from .controllers.tempo import TempoController
from .controls import ControlsDock
from .dialog_focus import DialogFocus
from .playback import Playback
from .shortcuts import SHORTCUTS, key, shortcuts_html
from .undo_actions import undo_actions
from .views import AttentionPanel, MetricsPanel, TimelineView, create_viewport
from .views.live_panel import LivePanel
from .views.notification_bar import NotificationBar
from .views.status_indicators import StatusIndicators
from .views.viewport import CAMERA_PRESETS
from .worker import InferenceService

log = logging.getLogger(__name__)

# Every command holds whole motion states (a 3-minute dance is 1.4 MB each), so an unbounded stack grows
# with every edit and resample of a long session; 100 steps back is 50 pin-and-resample cycles.
UNDO_LIMIT = 100
# The smallest size the window asks for (more on a large screen); it never opens larger than the screen's
# available area (a 1366x768 or a 1280x720 screen gets a window that fits, with docks that scroll and tab).
PREFERRED_SIZE = (1440, 900)


class MainWindow(QMainWindow):
    """The MoFusion Studio editor."""

    def __init__(self, checkpoint=None, audio=None, project=None, *, threads: int | None = None,
                 device: str = "auto", settings: QSettings | None = None, autosave_dir=None,
                 offer_recovery: bool = True, parent: QWidget | None = None):
        super().__init__(parent)
        self.setWindowTitle("MoFusion Studio")
        self.setAcceptDrops(True)
        self.qsettings = settings if settings is not None else QSettings("MoFusion", "MoFusion Studio")
        self.model = md = EditorModel()
        self.undo_stack = UndoStack(UNDO_LIMIT)
        self.service = InferenceService(self, threads=threads, device=device)
        self.playback = Playback(self)
        self.notifications: list[tuple[str, str]] = []
        self._closing = False
        md.message.connect(self.notify)            # first: a controller may have something to say as it starts
        md.status.connect(lambda text, ms: self.statusBar().showMessage(text, ms))

        self._build_views()
        self.viewport.watch(md)         # before the controllers: the skeleton read early is drawn at once
        self.indicators = StatusIndicators(self.statusBar())
        self.display = DisplayController(md, self.playback, self)
        self.generation = GenerationController(md, self.service, self.undo_stack, self.attention_dock.isVisible,
                                               self)
        self.generation_applied = self.generation.applied
        self.editing = EditingController(md, self.undo_stack, self.display.seek)
        self.tempo = TempoController(md, self.undo_stack)
        # the files, by role: what is opened, projects, crash recovery, exports
        self.recent = RecentFiles(self.qsettings)
        self.songs = SongsController(md, self.undo_stack, self.generation, self.recent, self)
        self.projects = ProjectsController(md, self.undo_stack, self.generation, self.songs, self.recent, self)
        self.autosave = AutosaveController(md, self.undo_stack, self.projects, self, autosave_dir)
        self.exports = ExportController(md, self.viewport, self.attention_panel, self.display, self.playback,
                                        self.recent, self)
        self.live = LiveController(md, self.display, self.live_panel, self.playback, self.projects.open_project,
                                   self.service, self)
        self._build_actions()
        self._build_menus()
        self._wire()
        self.fit_to_screen()
        self.dialog_focus = DialogFocus(self)     # the keyboard back after a dialog, with or without a window manager

        self.generation.show_skeleton_early(checkpoint)
        self._start = (checkpoint, audio, project, offer_recovery, 0)
        QTimer.singleShot(0, self._start_engine)

    def _start_engine(self) -> None:
        """Load the model, the song and the project once the window has drawn the skeleton: importing torch in
        the worker takes seconds and the GIL, and the first frame must not wait for it."""
        checkpoint, audio, project, offer_recovery, tries = self._start
        if self.isVisible() and self.viewport.frames_rendered == 0 and tries < 100:
            self._start = (checkpoint, audio, project, offer_recovery, tries + 1)
            QTimer.singleShot(10, self._start_engine)
            return
        self.generation.open_checkpoint(checkpoint, show_card=False)
        if audio is not None:
            self.songs.open_audio(audio)
        if project is not None:
            self.projects.open_project(project)
        if offer_recovery:
            QTimer.singleShot(0, self.autosave.offer_recovery)

    # --- construction ------------------------------------------------------------------------------
    def _dock(self, title: str, name: str, widget: QWidget, area) -> QDockWidget:
        dock = QDockWidget(title, self)
        dock.setObjectName(name)
        scroll = QScrollArea()                        # a small screen scrolls a dock instead of clipping it
        scroll.setWidgetResizable(True)
        scroll.setHorizontalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        scroll.setFrameShape(QFrame.Shape.NoFrame)
        scroll.setWidget(widget)
        dock.setWidget(scroll)
        self.addDockWidget(area, dock)
        return dock

    def _build_views(self) -> None:
        self.viewport = create_viewport(self)
        self.timeline = TimelineView()
        self.notification = NotificationBar()
        split = QSplitter(Qt.Orientation.Vertical)
        split.addWidget(self.viewport)
        split.addWidget(self.timeline)
        split.setStretchFactor(0, 4)
        split.setStretchFactor(1, 1)
        split.setChildrenCollapsible(False)
        central = QWidget()
        col = QVBoxLayout(central)
        col.setContentsMargins(4, 4, 4, 0)
        col.setSpacing(4)
        col.addWidget(self.notification)
        col.addWidget(split, 1)
        self.setCentralWidget(central)
        self.splitter = split

        self.controls = ControlsDock(self)
        self.addDockWidget(Qt.DockWidgetArea.LeftDockWidgetArea, self.controls)
        self.attention_panel = AttentionPanel()
        self.attention_panel.setMinimumSize(220, 220)
        self.attention_dock = self._dock("Attention on beats", "attention_dock", self.attention_panel,
                                         Qt.DockWidgetArea.RightDockWidgetArea)
        self.metrics_panel = MetricsPanel()
        self.metrics_dock = self._dock("Metrics", "metrics_dock", self.metrics_panel,
                                       Qt.DockWidgetArea.RightDockWidgetArea)
        self.live_panel = LivePanel()
        self.live_dock = self._dock("Live input", "live_dock", self.live_panel, Qt.DockWidgetArea.RightDockWidgetArea)
        self.tabifyDockWidget(self.attention_dock, self.live_dock)   # a tab of the right-hand docks, in full height
        self.live_dock.hide()                         # File > Live input… shows it
        # on a small screen the right-hand docks share their space as tabs; on a large one they stack
        self.attention_panel.link_time_axis(self.timeline.plot_widget)

    def fit_to_screen(self) -> None:
        """Open at the preferred size, never beyond the screen's available area, docks sized to fit."""
        screen = self.screen() or (self.windowHandle().screen() if self.windowHandle() else None)
        avail = screen.availableGeometry() if screen is not None else None
        w, h = PREFERRED_SIZE
        if avail is not None:
            # most of a large screen, all of a small one, never more than it has
            w = min(avail.width(), max(w, int(0.9 * avail.width())))
            h = min(avail.height(), max(h, int(0.9 * avail.height())))
        small = w < 1600 or h < 900
        if small:
            self.tabifyDockWidget(self.attention_dock, self.metrics_dock)
            self.attention_dock.raise_()
        side = max(240, min(430, int(0.27 * w)))
        self.resize(w, h)
        if avail is not None:
            self.move(avail.x() + max(0, (avail.width() - w) // 2), avail.y() + max(0, (avail.height() - h) // 2))
        self.resizeDocks([self.attention_dock], [side], Qt.Orientation.Horizontal)
        if not small:
            self.resizeDocks([self.attention_dock, self.metrics_dock], [int(0.62 * h), int(0.3 * h)],
                             Qt.Orientation.Vertical)
        self.splitter.setSizes([int(0.74 * h), max(140, int(0.2 * h))])

    def _action(self, text: str, slot, name: str | None = None, checkable: bool = False) -> QAction:
        a = QAction(text, self)
        if name is not None:
            a.setShortcut(key(name))
            a.setToolTip(f"{SHORTCUTS[name][1]} ({SHORTCUTS[name][0]})")
            a.setShortcutContext(Qt.ShortcutContext.WindowShortcut)
        a.setCheckable(checkable)
        a.triggered.connect(slot)
        self.addAction(a)
        return a

    def _build_actions(self) -> None:
        A, g, e, d, md = self._action, self.generation, self.editing, self.display, self.model
        s, f = self.songs, self.projects
        self.act_open_audio = A("Open song…", s.open_audio_dialog, "open_audio")
        self.act_open_checkpoint = A("Open checkpoint…", s.open_checkpoint_dialog)
        self.act_open_project = A("Open project…", f.open_project_dialog, "open_project")
        self.act_import_motion = A("Import motion…", s.import_motion_dialog)
        self.act_live = A("Live input…", self.show_live)
        self.act_save = A("Save project", f.save_project, "save")
        self.act_save_as = A("Save project as…", f.save_project_as, "save_as")
        self.act_export = {k: A(text, lambda _=False, k=k: self.exports.export_dialog(k)) for k, text in
                           (("bvh", "BVH…"), ("npz", "NPZ…"), ("mp4", "MP4 with music…"),
                            ("png", "Attention heatmap PNG…"))}
        self.act_quit = A("Quit", self.close, "quit")
        self.act_undo, self.act_redo = undo_actions(self.undo_stack, self)
        self.act_undo.setShortcut(key("undo"))
        self.act_redo.setShortcut(key("redo"))
        self.addAction(self.act_undo)
        self.addAction(self.act_redo)
        self.act_play = A("Play / pause", self.playback.toggle, "play")
        self.act_generate = A("Generate", g.generate, "generate")
        self.act_cancel = A("Cancel generation", g.cancel, "cancel")
        self.act_new_seed = A("New seed", self.controls.randomize_seed, "new_seed")
        self.act_pin = A("Pin keyframe", lambda: e.pin_keyframe(), "pin_keyframe")
        self.act_unpin = A("Unpin here", e.unpin_here, "unpin")
        self.act_reroll = A("Re-roll window", lambda: g.reroll(), "reroll")
        self.act_pin_seed = A("Pin seed range", e.pin_seed)
        self.act_clear_pins = A("Clear pins", e.clear_pins)
        self.act_resample = A("Resample now", g.resample)
        self.act_tap_tempo = A("Tap tempo", self.tempo.tap, "tap_tempo")
        self.act_snap = A("Snap keyframes to beats", lambda on: md.update_settings(snap_to_beats=bool(on)),
                          checkable=True)
        self.act_regenerate_all = A("Pin edits regenerate everything",
                                    lambda on: md.update_settings(regenerate_all=bool(on)), checkable=True)
        self.act_set_loop = A("Loop 4 s around the playhead", lambda: d.set_region_here("loop", 4.0))
        self.act_clear_loop = A("Clear loop", lambda: md.set_loop(None))
        self.act_set_window = A("Re-roll window: 2 s around the playhead", lambda: d.set_region_here("window", 2.0))
        self.act_clear_window = A("Clear re-roll window", lambda: md.set_window(None))
        for name, slot in (("prev_frame", lambda: d.step_frames(-1)), ("next_frame", lambda: d.step_frames(1)),
                           ("prev_second", lambda: d.step_frames(-round(md.fps))),
                           ("next_second", lambda: d.step_frames(round(md.fps))),
                           ("home", lambda: d.seek(0.0)), ("end", lambda: d.seek(md.duration)),
                           ("prev_candidate", lambda: e.step_candidate(-1)),
                           ("next_candidate", lambda: e.step_candidate(1))):
            A("", slot, name)

    def _choice_menu(self, menu: QMenu, title: str, items, current, slot) -> QMenu:
        sub = menu.addMenu(title)
        group = QActionGroup(self)
        for label, value in items:
            a = sub.addAction(label)
            a.setCheckable(True)
            a.setChecked(value == current)
            a.triggered.connect(lambda _=False, v=value: slot(v))
            group.addAction(a)
        return sub

    def _build_menus(self) -> None:
        mb, e = self.menuBar(), self.editing
        m = mb.addMenu("&File")
        for a in (self.act_open_audio, self.act_open_checkpoint, self.act_open_project, self.act_import_motion,
                  self.act_live):
            m.addAction(a)
        self.recent_menu = m.addMenu("Open recent")
        self.recent_menu.aboutToShow.connect(
            lambda: self.recent.fill_recent(self.recent_menu, self.projects.open_project, self.songs.open_audio))
        m.addSeparator()
        m.addAction(self.act_save)
        m.addAction(self.act_save_as)
        ex = m.addMenu("Export")
        for a in self.act_export.values():
            ex.addAction(a)
        m.addSeparator()
        m.addAction(self.act_quit)

        m = mb.addMenu("&Edit")
        m.addAction(self.act_undo)
        m.addAction(self.act_redo)
        m.addSeparator()
        for a in (self.act_pin, self.act_pin_seed, self.act_unpin, self.act_clear_pins, self.act_resample,
                  self.act_snap, self.act_regenerate_all, self.act_tap_tempo):
            m.addAction(a)
        m.addSeparator()
        for a in (self.act_set_loop, self.act_clear_loop, self.act_set_window, self.act_clear_window,
                  self.act_reroll):
            m.addAction(a)
        self.history_menu = m.addMenu("Restore variation")
        self.history_menu.aboutToShow.connect(lambda: e.fill_history(self.history_menu))

        m = mb.addMenu("&Generate")
        for a in (self.act_generate, self.act_cancel, self.act_new_seed):
            m.addAction(a)

        m = mb.addMenu("&View")
        vp, d = self.viewport, self.display
        cam = self._choice_menu(m, "Camera", [(n.capitalize(), n) for n in CAMERA_PRESETS], vp.camera_preset,
                                vp.set_camera_preset)
        cam.addSeparator()
        self.act_auto_frame = cam.addAction("Keep the dancer in view")
        self.act_auto_frame.setCheckable(True)
        self.act_auto_frame.setChecked(vp.auto_frame)
        self.act_auto_frame.toggled.connect(vp.set_auto_frame)
        self._choice_menu(m, "Colour bones by", [(n, n) for n in DIAGNOSTICS], "none", self.model.set_diagnostic)
        self._choice_menu(m, "Playback speed", [(f"{s:g}x" + ("" if s == 1.0 else " (silent)"), s) for s in SPEEDS],
                          1.0, d.set_speed)
        self.act_smooth = m.addAction("Smooth playback (poses between frames)")
        self.act_smooth.setCheckable(True)
        self.act_smooth.setChecked(d.smooth_playback)
        self.act_smooth.toggled.connect(d.set_smooth_playback)
        m.addSeparator()
        m.addAction(self.act_play)
        m.addSeparator()
        for dock in (self.controls, self.attention_dock, self.metrics_dock, self.live_dock):
            m.addAction(dock.toggleViewAction())

        m = mb.addMenu("&Help")
        m.addAction("Keyboard shortcuts", self.show_shortcuts)
        m.addAction("Model card", self.show_model_card)
        m.addAction("About MoFusion Studio", self._about)

    def _wire(self) -> None:
        md, c, tl, g, e, d = self.model, self.controls, self.timeline, self.generation, self.editing, self.display
        for view in (c, tl, self.metrics_panel, self.attention_panel, self.indicators, self.live_panel):
            view.watch(md)
        md.settings_changed.connect(self._on_settings_changed)
        e.pins_edited.connect(g.pins_edited)
        g.model_loaded.connect(self.projects.apply_pending_project)
        g.card_requested.connect(self.show_model_card)
        self.projects.title_changed.connect(self.setWindowTitle)

        c.generate_clicked.connect(g.generate)
        c.cancel_clicked.connect(g.cancel)
        c.open_audio_clicked.connect(self.songs.open_audio_dialog)
        c.settings_edited.connect(lambda: md.set_settings(c.settings()))
        c.pin_keyframe_clicked.connect(lambda: e.pin_keyframe())
        c.pin_seed_clicked.connect(e.pin_seed)
        c.pin_group_clicked.connect(e.pin_group)
        c.unpin_clicked.connect(e.unpin_here)
        c.clear_pins_clicked.connect(e.clear_pins)
        c.resample_clicked.connect(g.resample)
        c.candidate_selected.connect(e.select_candidate)
        c.keep_clicked.connect(e.keep_candidate)
        c.reroll_clicked.connect(lambda: g.reroll())
        t, tc = c.tempo, self.tempo
        for signal, slot in ((t.halve_clicked, tc.halve), (t.double_clicked, tc.double), (t.tap_clicked, tc.tap),
                             (t.reset_clicked, tc.reset), (t.bpm_typed, tc.set_bpm), (t.meter_chosen, tc.set_meter)):
            signal.connect(slot)

        tl.seek_requested.connect(d.seek)
        tl.scrub.connect(d.seek)
        tl.loop_changed.connect(md.set_loop)
        tl.window_changed.connect(md.set_window)
        tl.context_menu_requested.connect(self.timeline_menu_at)
        self.attention_panel.seek_requested.connect(d.seek)
        self.attention_panel.set_score_function(d.attention_score)
        self.viewport.joint_dragged.connect(e.pin_joint)
        self.playback.notice.connect(lambda t: self.notify("info", t))

    def _on_settings_changed(self) -> None:
        s = self.model.settings
        for action, on in ((self.act_snap, s.snap_to_beats), (self.act_regenerate_all, s.regenerate_all)):
            action.blockSignals(True)
            action.setChecked(on)
            action.blockSignals(False)

    def timeline_menu_at(self, seconds: float, global_pos) -> QMenu:
        """Right click on the timeline: act on the bar of the song under the pointer."""
        bar = self.display.bar_at(seconds)
        menu = QMenu(self)
        menu.addAction(f"Re-roll this bar ({bar[0]:.2f}-{bar[1]:.2f} s)", lambda: self.generation.reroll(bar))
        menu.addAction("Loop this bar", lambda: self.model.set_loop(*bar))
        menu.addAction("Pin keyframe here", lambda: (self.display.seek(seconds), self.editing.pin_keyframe()))
        menu.setEnabled(self.model.motion is not None)
        self.timeline_menu = menu
        if global_pos is not None:
            menu.popup(global_pos)
        return menu

    def show_live(self) -> None:
        """File > Live input…: the Live dock, its inputs listed afresh."""
        self.live_dock.show()
        self.live_dock.raise_()
        if not self.live.running:
            self.live.refresh_inputs()

    # --- notifications -------------------------------------------------------------------------------
    def notify(self, level: str, text: str) -> None:
        """Non-modal: a strip above the views plus the status bar; never blocks the event loop."""
        self.notifications.append((level, text))
        self.notification.show_message(level, text)
        self.statusBar().showMessage(text, 10000)
        if level == "error":
            log.warning("%s", text)

    # --- drag and drop: songs and projects ----------------------------------------------------------
    def dragEnterEvent(self, event) -> None:  # noqa: N802 (Qt naming)
        if self.projects.dropped_path(event.mimeData()) is not None:
            event.acceptProposedAction()

    def dropEvent(self, event) -> None:  # noqa: N802
        path = self.projects.dropped_path(event.mimeData())
        if path is not None:
            event.acceptProposedAction()
            self.projects.open_dropped(path)

    # --- dialogs -------------------------------------------------------------------------------------
    def _text_dialog(self, title: str, html: str | None = None, markdown: str | None = None) -> QDialog:
        dlg = QDialog(self)
        dlg.setWindowTitle(title)
        dlg.setAttribute(Qt.WidgetAttribute.WA_DeleteOnClose)
        col = QVBoxLayout(dlg)
        view = QTextBrowser()
        view.setOpenExternalLinks(True)
        if markdown is not None:
            view.setMarkdown(markdown)
        else:
            view.setHtml(html or "")
        col.addWidget(view)
        buttons = QDialogButtonBox(QDialogButtonBox.StandardButton.Close)
        buttons.rejected.connect(dlg.close)
        col.addWidget(buttons)
        dlg.resize(560, 480)
        dlg.show()                                   # non-modal: playback and generation go on
        return dlg

    def show_shortcuts(self) -> QDialog:
        return self._text_dialog("Keyboard shortcuts", html=shortcuts_html())

    def show_model_card(self) -> QDialog:
        card = self.model.model_card or "This checkpoint has no model card."
        return self._text_dialog(f"Model card — {Path(self.model.checkpoint_path or 'model').name}", markdown=card)

    def _about(self) -> None:
        self._text_dialog("About MoFusion Studio", html=(
            "<h3>MoFusion Studio</h3><p>Generate, inspect and edit dances from music with a denoising "
            "diffusion model, after <i>MoFusion: A Framework for Denoising-Diffusion-based Motion "
            "Synthesis</i> (Dabral et al., CVPR 2023).</p>"))

    # --- shutdown ------------------------------------------------------------------------------------
    def closeEvent(self, event) -> None:  # noqa: N802
        if not self._closing:
            self._closing = True
            self.generation.resample_timer.stop()
            self.live.shutdown()
            self.display.stop()
            self.playback.shutdown()
            self.service.shutdown()
            self.autosave.close()
            self.viewport.shutdown()
        super().closeEvent(event)
