"""Display: the one frame clock (the model's playhead), stepped by playback, by a live take and by a video export;
playback's song, loop and length; the metrics; the attention score.

The clock is the model's (``EditorModel.set_playhead``, ``set_live_frame``); only this controller steps it, and
it poses no view: the viewport, the timeline, the attention panel and the status bar follow the model themselves
(their ``watch``).
"""
from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from PySide6.QtCore import QObject, QTimer

from core.editing.display import motion_metrics
from core.editing.model import EditorModel
from core.features.audio import AUDIO_FPS

from ..playback import Playback

SPEEDS = (0.25, 0.5, 1.0, 1.5, 2.0)
LIVE_TICK_MS = 16            # a live take's player is asked for its frame this often (the player skips none)


class DisplayController(QObject):
    """The one playhead (the model's frame and subframe): the song's playback clock drives it while playing, a
    live take's player while one is shown (:meth:`follow_live`), a video export frame by frame
    (:meth:`seek_frame`)."""

    def __init__(self, model: EditorModel, playback: Playback, parent: QObject | None = None):
        super().__init__(parent)
        self.model = md = model
        self.playback = playback
        self.smooth_playback = True   # show poses between the motion's frames at the display rate
        self.live_drawn: list[int] = []   # the live take's frames shown, in order (the last take's)
        self._live: Callable | None = None
        self._live_timer = QTimer(self)
        self._live_timer.setInterval(LIVE_TICK_MS)
        self._live_timer.timeout.connect(self._live_tick)

        md.checkpoint_changed.connect(self._on_checkpoint_changed)
        md.audio_changed.connect(self._on_audio_changed)
        md.motion_changed.connect(self._on_motion_changed)
        md.tempo_changed.connect(self.update_metrics)      # the beats the metrics are measured against
        md.loop_changed.connect(self._on_loop_changed)
        playback.position_changed.connect(self.on_clock)
        playback.playing_changed.connect(self.on_playing_changed)

    def stop(self) -> None:
        self._live_timer.stop()

    @property
    def subframe(self) -> float:
        """How far past the current frame the clock is, in frames [0, 1) (the model's)."""
        return self.model.subframe

    # --- the clock: playback ---------------------------------------------------------------------------
    def seek(self, seconds: float) -> None:
        self.playback.seek(max(0.0, float(seconds)))
        self.model.set_playhead(int(math.floor(max(0.0, seconds) * self.model.fps + 1e-6)))

    def seek_frame(self, frame: int) -> None:
        """The clock on ``frame`` exactly (a video export steps it so, frame by frame)."""
        self.playback.seek(max(0, int(frame)) / self.model.fps)
        self.model.set_playhead(int(frame))

    def step_frames(self, n: int) -> None:
        self.seek((self.model.current_frame + n) / self.model.fps)

    def set_speed(self, speed: float) -> None:
        self.playback.set_speed(speed)
        if speed != 1.0:
            self.model.notify(f"Playback at {speed:g}x is silent (the music is never time-stretched)")

    def on_clock(self, seconds: float) -> None:
        md = self.model
        pos = max(0.0, seconds) * md.fps
        frame = int(math.floor(pos + 1e-6))
        playing = self.playback.playing
        frac = min(max(pos - frame, 0.0), 1.0) if self.smooth_playback and playing else 0.0
        if frame == md.current_frame and abs(frac - md.subframe) <= 1e-3:
            return                                    # the same moment, as far as the eye can tell
        md.set_playhead(frame, frac)                  # the views follow (playhead_changed, subframe_changed)

    def on_playing_changed(self, playing: bool) -> None:
        self.model.set_playing(playing, self.playback.audible)
        if not playing:
            self.show_whole_frame()      # paused: show exactly the frame a pin would take

    def set_smooth_playback(self, on: bool) -> None:
        self.smooth_playback = bool(on)
        if not on:
            self.show_whole_frame()

    def show_whole_frame(self) -> None:
        if self.model.subframe:
            self.model.set_playhead(self.model.current_frame)

    # --- the clock: a live take ------------------------------------------------------------------------
    def follow_live(self, frame_at: Callable[[float], tuple[int, np.ndarray] | None] | None) -> None:
        """Step the clock on a live take: ``frame_at(now)`` (``core.live.player.LivePlayer.frame_at``: the frame
        due at ``time.perf_counter()`` on the take's audio clock, or None) is asked every :data:`LIVE_TICK_MS`,
        and each new frame is the model's ``live_pose``. None: the take is over, the motion is shown again."""
        self._live = frame_at
        if frame_at is None:
            self._live_timer.stop()
            self.model.set_live_frame(None)
            return
        self.live_drawn = []
        self._live_timer.start()

    def _live_tick(self) -> None:
        if self._live is None:
            return
        got = self._live(time.perf_counter())
        if got is None:
            return
        k, pose = got
        if (self.live_drawn and k == self.live_drawn[-1]) or self.model.skeleton is None:
            return
        self.model.set_live_frame(k, pose)
        self.live_drawn.append(k)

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

    # --- model changes ------------------------------------------------------------------------------
    def _on_checkpoint_changed(self) -> None:
        info = self.model.checkpoint
        self.model.show_status(f"Model: {Path(info.path).name if info.path else 'demo'} "
                               f"({info.skeleton.n_joints} joints, {info.fps:g} fps)")
        self._on_motion_changed()

    def _on_audio_changed(self) -> None:
        a = self.model.audio
        if a is None:
            self.playback.set_audio(None)
            return
        self.playback.set_audio(a.samples, a.sr, a.path)
        self.playback.set_duration(self.model.duration)
        self.model.show_status(f"Song: {Path(a.path).name} ({a.duration:.1f} s, {len(a.beats)} beats)")

    def update_metrics(self) -> None:
        md = self.model
        if md.motion is None or md.skeleton is None:
            md.set_metrics({})
            return
        beats = md.beats if md.audio is not None else None
        md.set_metrics(motion_metrics(md.motion, md.skeleton, md.fps, beats, md.sampling_ms, md.generation_fit))

    def _on_motion_changed(self) -> None:
        self.playback.set_duration(self.model.duration)
        self.update_metrics()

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
