"""Display: the playhead, playback, what the viewport shows, diagnostics, metrics and the attention views."""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
from PySide6.QtCore import QObject, QTimer

from core.editing.display import DIAGNOSTICS, bone_diagnostic, ghost_poses, motion_metrics, pose_at
from core.editing.model import EditorModel
from core.features.audio import AUDIO_FPS

from ..playback import Playback
from ..views.attention_panel import AttentionPanel
from ..views.status_indicators import StatusIndicators
from ..views.timeline import TimelineView

# While playing, the timeline and attention playheads and the time label follow at most this often: under
# software OpenGL every repaint of those plots costs as much as the 3D frame, and the skeleton (drawn
# every frame) is what the eye follows. Paused, seeks and steps update them at once.
INDICATOR_MS = 50
# The attention panel's playhead moves less often and in its own repaint (Qt uploads the bounding box of all
# dirty widgets to the compositor in one piece, so repainting it with the timeline costs a whole-window upload).
ATTENTION_PLAYHEAD_MS = 200
SPEEDS = (0.25, 0.5, 1.0, 1.5, 2.0)
_DIAGNOSTIC_UNITS = {"bone-length error": "bone length std (mm)", "foot skating": "foot skating (% of frames)"}


class DisplayController(QObject):
    """The one playhead (the model's frame, driven by the playback clock while playing) and what every view
    shows of the motion at it."""

    def __init__(self, model: EditorModel, playback: Playback, viewport, timeline: TimelineView,
                 attention_panel: AttentionPanel, indicators: StatusIndicators, parent: QObject | None = None):
        super().__init__(parent)
        self.model = md = model
        self.playback = playback
        self.viewport = viewport
        self.timeline = timeline
        self.attention_panel = attention_panel
        self.indicators = indicators
        self.subframe = 0.0           # how far past current_frame the playing clock is, in frames [0, 1)
        self.smooth_playback = True   # show poses between the motion's frames at the display rate
        self.diagnostic = "none"
        self.diag_values: np.ndarray | None = None
        self._indicators_at = -math.inf
        self._indicator_timer = QTimer(self)
        self._indicator_timer.setSingleShot(True)
        self._indicator_timer.timeout.connect(self.update_indicators)
        self._attention_timer = QTimer(self)
        self._attention_timer.setSingleShot(True)
        self._attention_timer.setInterval(ATTENTION_PLAYHEAD_MS)
        self._attention_timer.timeout.connect(self._update_attention_playhead)
        self._reframe_next = True     # a new motion or skeleton: the camera snaps to the dancer
        self._framed_frames: int | None = None  # the dance length the timeline was last zoomed to

        md.checkpoint_changed.connect(self._on_checkpoint_changed)
        md.audio_changed.connect(self._on_audio_changed)
        md.motion_changed.connect(self._on_motion_changed)
        md.preview_changed.connect(self.show_frame)
        md.pins_changed.connect(self.show_frame)        # the keyframes' ghosts
        md.playhead_changed.connect(self._on_playhead)
        md.tempo_changed.connect(self._on_tempo_changed)
        md.song_status_changed.connect(self._on_song_status)
        md.loop_changed.connect(self._on_loop_changed)
        playback.position_changed.connect(self.on_clock)
        playback.playing_changed.connect(self.on_playing_changed)

    def stop(self) -> None:
        self._indicator_timer.stop()
        self._attention_timer.stop()

    # --- the playhead -------------------------------------------------------------------------------
    def seek(self, seconds: float) -> None:
        self.subframe = 0.0
        self.playback.seek(max(0.0, float(seconds)))
        self.model.current_frame = int(math.floor(max(0.0, seconds) * self.model.fps + 1e-6))

    def step_frames(self, n: int) -> None:
        self.seek((self.model.current_frame + n) / self.model.fps)

    def set_speed(self, speed: float) -> None:
        self.playback.set_speed(speed)
        if speed != 1.0:
            self.model.notify(f"Playback at {speed:g}x is silent (the music is never time-stretched)")

    def on_clock(self, seconds: float) -> None:
        pos = max(0.0, seconds) * self.model.fps
        frame = int(math.floor(pos + 1e-6))
        playing = self.playback.playing
        frac = min(max(pos - frame, 0.0), 1.0) if self.smooth_playback and playing else 0.0
        moved = abs(frac - self.subframe) > 1e-3
        self.subframe = frac
        if frame != self.model.current_frame:
            self.model.current_frame = frame          # emits playhead_changed -> _on_playhead -> show_frame
        elif moved:
            self.show_frame()                         # the same frame, a later moment of it

    def on_playing_changed(self, playing: bool) -> None:
        self.indicators.set_playing(playing, self.playback.audible)
        if not playing:
            self.show_whole_frame()      # paused: show exactly the frame a pin would take

    def set_smooth_playback(self, on: bool) -> None:
        self.smooth_playback = bool(on)
        if not on:
            self.show_whole_frame()

    def show_whole_frame(self) -> None:
        if self.subframe:
            self.subframe = 0.0
            self.show_frame()

    def _on_playhead(self, frame: int) -> None:
        self.show_frame()
        now = time.monotonic()
        if not self.playback.playing or now - self._indicators_at >= INDICATOR_MS / 1000.0:
            # in the same event-loop turn as the 3D frame, so that both reach the screen in one flush
            self._indicator_timer.stop()
            self.update_indicators()
        elif not self._indicator_timer.isActive():
            self._indicator_timer.start(max(1, int(INDICATOR_MS - 1000.0 * (now - self._indicators_at))))

    def update_indicators(self) -> None:
        """The playhead on the timeline and the attention panel, and the time in the status bar."""
        self._indicators_at = time.monotonic()
        frame = self.model.current_frame
        t = frame / self.model.fps
        self.timeline.set_playhead(t)
        self.indicators.set_time(t, frame)
        if not self.playback.playing:
            self._attention_timer.stop()
            self._update_attention_playhead()
        elif not self._attention_timer.isActive():
            self._attention_timer.start()

    def _update_attention_playhead(self) -> None:
        self.attention_panel.set_playhead(self.model.current_frame / self.model.fps)

    def _on_loop_changed(self) -> None:
        self.playback.set_loop(*(self.model.loop or (None, None)))

    def set_region_here(self, which: str, width: float) -> None:
        md = self.model
        t = md.current_time
        end = max(md.duration, width)
        a = min(max(0.0, t - width / 2), max(0.0, end - width))
        (md.set_loop if which == "loop" else md.set_window)(a, a + width)

    def bar_at(self, seconds: float, beats_per_bar: int | None = None) -> tuple[float, float]:
        """The bar of the song around ``seconds`` (from a downbeat, the song's meter or ``beats_per_bar``
        beats, at its corrected tempo), else 2 s around it."""
        md = self.model
        beats = np.asarray(md.beats, dtype=np.float64)
        tempo = md.tempo
        downbeat = tempo.downbeat if tempo is not None else 0
        beats_per_bar = beats_per_bar or (tempo.beats_per_bar if tempo is not None else 4)
        if len(beats) > beats_per_bar:
            i = int(np.searchsorted(beats, seconds, side="right")) - 1
            i = max(0, min(i, len(beats) - 1))
            first = max(0, i - ((i - downbeat) % beats_per_bar))
            last = min(first + beats_per_bar, len(beats) - 1)
            if beats[last] > beats[first]:
                return float(beats[first]), float(beats[last])
        return max(0.0, seconds - 1.0), seconds + 1.0

    # --- the viewport -------------------------------------------------------------------------------
    def reframe(self) -> None:
        """After loading or restoring a project: the camera finds the dancer again at the next pose, and the
        timeline shows the dance, as for a new dance."""
        self._reframe_next = True
        self.frame_dance()
        self.show_frame()

    def redraw(self) -> None:
        """Draw the motion's overlays (root trail, ghosts) and pose again, as the view shows them."""
        self._draw_trail()
        self.show_frame()

    def _draw_trail(self) -> None:
        md = self.model
        root = None if md.motion is None else md.motion[:, 0].astype(np.float64)
        self.viewport.set_trail(root if root is not None and len(root) >= 2 else None)

    def frame_dance(self) -> None:
        """The timeline, and the heatmap linked to it, show the dance's span rather than the whole song, where
        a 30 s dance on a 5-minute song is a sliver."""
        md, tl = self.model, self.timeline
        if md.motion is None:
            return
        self._framed_frames = md.n_frames
        tl.set_visible_range(0.0, min(tl.duration, md.duration * 1.05))

    def show_frame(self) -> None:
        """Pose the viewport at the playhead: the live preview while sampling, else the motion."""
        md = self.model
        if md.skeleton is None:
            return
        f, a = md.current_frame, self.subframe
        vp = self.viewport
        if md.preview is not None:
            prev = md.preview
            vp.set_pose(pose_at(prev[0], min(f, prev.shape[1] - 1), a))
            ghosts = ghost_poses(md, f, a, candidates=False)
            ghosts += [pose_at(prev[k], min(f, prev.shape[1] - 1), a) for k in range(1, prev.shape[0])]
        elif md.motion is not None:
            vp.set_pose(pose_at(md.motion, f, a))
            ghosts = ghost_poses(md, f, a)
        else:
            return
        if self._reframe_next:
            self._reframe_next = False
            vp.reframe()
        vp.set_ghosts(ghosts)

    def set_diagnostic(self, name: str) -> None:
        if name not in DIAGNOSTICS:
            raise ValueError(f"unknown diagnostic {name!r}; choose one of {', '.join(DIAGNOSTICS)}")
        self.diagnostic = name
        self._refresh_diagnostic()

    def _refresh_diagnostic(self) -> None:
        md = self.model
        if md.skeleton is None:
            return
        values = None
        if self.diagnostic != "none" and md.motion is not None:
            values = bone_diagnostic(self.diagnostic, md.motion, md.skeleton, md.fps)
        self.diag_values = values
        self.viewport.set_bone_scalars(values, _DIAGNOSTIC_UNITS.get(self.diagnostic, ""))

    # --- model changes ------------------------------------------------------------------------------
    def _on_checkpoint_changed(self) -> None:
        info = self.model.checkpoint       # the viewport draws the new skeleton itself (Viewport.watch)
        self.model.show_status(f"Model: {Path(info.path).name if info.path else 'demo'} "
                               f"({info.skeleton.n_joints} joints, {info.fps:g} fps)")
        self._reframe_next = True
        self._on_motion_changed()

    def _on_audio_changed(self) -> None:
        a = self.model.audio
        tl, pb = self.timeline, self.playback
        if a is None:
            tl.clear_audio()
            pb.set_audio(None)
            return
        tl.set_audio(a.samples, a.sr)
        pb.set_audio(a.samples, a.sr, a.path)
        self.update_durations()
        self.model.show_status(f"Song: {Path(a.path).name} ({a.duration:.1f} s, {len(a.beats)} beats)")

    def _on_song_status(self) -> None:
        """A song still loading: its early waveform on the timeline, until the song itself arrives."""
        st = self.model.song_status
        if st.loading and st.waveform is not None and self.model.audio is None:
            self.timeline.set_audio(st.waveform, st.waveform_rate)

    def _on_tempo_changed(self) -> None:
        """The song's beats changed (a new song, a tempo correction): the beat grid and the metrics follow."""
        self.timeline.set_music_beats(self.model.beats)
        self.update_metrics()                 # the heatmap's beat lines follow by itself (AttentionPanel.watch)

    def update_durations(self) -> None:
        md, tl = self.model, self.timeline
        total = max(md.duration, md.audio.duration if md.audio is not None else 0.0)
        before = tl.duration
        tl.set_duration(max(total, 1.0 / md.fps))
        if tl.duration != before:
            self.frame_dance()        # a song arriving after its dance (a project opened) keeps the dance in view
        self.playback.set_duration(md.duration)

    def update_metrics(self) -> None:
        md = self.model
        if md.motion is None or md.skeleton is None:
            md.set_metrics({})
            return
        beats = md.beats if md.audio is not None else None
        md.set_metrics(motion_metrics(md.motion, md.skeleton, md.fps, beats, md.sampling_ms, md.generation_fit))

    def _on_motion_changed(self) -> None:
        md = self.model
        self.update_durations()
        vp, tl = self.viewport, self.timeline
        if md.motion is None or md.skeleton is None:
            vp.set_trail(None)
            tl.set_kinematic_beats(None)
            self.diag_values = None
            self._framed_frames = None
            return
        if md.n_frames != self._framed_frames:
            self.frame_dance()        # a new dance (not an edit of the shown one)
        from core.metrics import MetricError, motion_beats
        self._draw_trail()
        try:
            tl.set_kinematic_beats(motion_beats(md.motion, md.fps) if md.n_frames >= 3 else None)
        except MetricError:
            tl.set_kinematic_beats(None)
        self._refresh_diagnostic()
        self.update_metrics()
        self.show_frame()

    def attention_score(self, attn, music_start: float = 0.0) -> str:
        from core.metrics import MetricError, attention_beat_mass
        if self.model.audio is None:
            return ""
        b = self.model.beats - music_start
        b = b[(b >= 0) & (b <= attn.shape[1] / AUDIO_FPS)]
        try:
            m = attention_beat_mass(attn, b, AUDIO_FPS)
        except MetricError as e:
            return f"attention-on-beats score unavailable: {e}"
        ratio = m.fraction / m.uniform_fraction if m.uniform_fraction > 0 else math.nan
        return (f"on-beat attention mass {100 * m.fraction:.1f}% vs {100 * m.uniform_fraction:.1f}% if uniform "
                f"(×{ratio:.2f}; >1 means the model looks at the beats)")
