"""The editor's one data model: the loaded checkpoint's facts, song, motion, candidates, pins, settings,
playhead, regions, results and variations, and what the views show of them (the clock, playing or not, the
sampling progress, the bones' diagnostic, a live take's frame, a video being rendered, the live input's status).
Qt-free: views and controllers subscribe to its events (:class:`~core.editing.events.Event`), tests drive it
without an event loop.

Every setter validates, stores, then emits. Arrays handed in are copied (or taken when read-only already),
arrays handed out are the model's own and read-only, so a view can never change the data behind the model's
back and the worker thread never shares a writable array with the GUI. The settings are handed out as a copy:
they change only through :meth:`EditorModel.set_settings` / :meth:`EditorModel.update_settings`, which
validate. The motion shown is always playable by the project's rig (``rig_offsets``: one offset per bone),
so the BVH, the NPZ and the video are this motion.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from core.io.checkpoint import CheckpointConfig

from .display import DIAGNOSTICS, Overlays
from .events import Event
from .history import HistoryEntry, bounded
from .live_status import LiveStatus
from .pins import Pins
from .settings import GenerationSettings
from .song import SongStatus
from .tempo import SongTempo, Tempo, TempoCorrection


@dataclass
class CheckpointInfo:
    """What the editor knows of a loaded checkpoint (the worker's ``Pipeline`` stays on its thread)."""

    path: str | None
    skeleton: object
    fps: float
    card: str | None
    window: int
    has_music: bool
    has_text: bool
    config: CheckpointConfig = field(repr=False, default_factory=CheckpointConfig)   # its styles, tempi, ...


@dataclass(frozen=True, eq=False)
class MotionState:
    """What a motion edit replaces, for undo: the motion, its candidates and which one is shown."""

    motion: np.ndarray | None
    candidates: tuple[np.ndarray, ...] = ()
    candidate_index: int = 0


@dataclass
class AudioData:
    path: str | None
    samples: np.ndarray            # mono float32 at ``sr``, for playback and the waveform
    sr: int
    beats: np.ndarray              # seconds, tracked without a style (or the song's tempo map)
    music: object = field(default=None, repr=False)   # core.pipeline.MusicCondition for conditioning
    # the beats tracked at a style's level (core.features.tempo.STYLE_TEMPO_PRIOR's styles) where they differ from
    # ``beats``: found with them, so that a prompt naming the style re-levels the song without analysing it again
    levels: dict = field(default_factory=dict, repr=False)

    @property
    def duration(self) -> float:
        return len(self.samples) / float(self.sr)

    def beats_at(self, style: str | None) -> np.ndarray:
        """The song's beats at ``style``'s level (None, or a style without a level of its own: ``beats``)."""
        return self.levels.get(style, self.beats) if style else self.beats


@dataclass(frozen=True)
class Progress:
    """A sampling run's progress as the status bar shows it: ``step`` of ``total`` denoising steps done, at
    ``ms_per_step`` (None before the first step is timed)."""

    step: int
    total: int
    ms_per_step: float | None = None

    def __post_init__(self):
        if int(self.step) < 0 or int(self.total) < 0:
            raise ValueError(f"progress counts steps from 0, got step {self.step} of {self.total}")
        object.__setattr__(self, "step", int(self.step))
        object.__setattr__(self, "total", int(self.total))
        if self.ms_per_step is not None:
            object.__setattr__(self, "ms_per_step", float(self.ms_per_step))


def _region(start: float | None, end: float | None) -> tuple[float, float] | None:
    return None if start is None or end is None or not end > start else (float(start), float(end))


class EditorModel:
    """The project being edited. Setters clamp or validate, store, then emit; nothing here draws."""

    def __init__(self):
        self.audio_changed = Event("audio_changed")
        self.checkpoint_changed = Event("checkpoint_changed")
        self.motion_changed = Event("motion_changed")
        self.preview_changed = Event("preview_changed")
        self.pins_changed = Event("pins_changed")
        self.playhead_changed = Event("playhead_changed")       # (frame,): a new frame (its subframe with it)
        self.subframe_changed = Event("subframe_changed")       # the clock moved within its frame (smooth playback)
        self.playing_changed = Event("playing_changed")         # (playing,): the clock runs on the song, or stops
        self.progress_changed = Event("progress_changed")       # the sampling run's Progress (or None: none runs)
        self.diagnostic_changed = Event("diagnostic_changed")   # the bones' colouring (core.editing.display)
        self.live_pose_changed = Event("live_pose_changed")     # a live take's frame shown, or none any more
        self.live_status_changed = Event("live_status_changed")  # the live input's LiveStatus
        self.rendering_changed = Event("rendering_changed")     # a video is rendered (its overlays), or no more
        self.reframe_requested = Event("reframe_requested")     # show the whole dance again (a project opened)
        self.skeleton_announced = Event("skeleton_announced")   # (skeleton,): the rest pose to draw while loading
        self.candidates_changed = Event("candidates_changed")
        self.settings_changed = Event("settings_changed")
        self.attention_changed = Event("attention_changed")
        self.metrics_changed = Event("metrics_changed")
        self.loop_changed = Event("loop_changed")
        self.window_changed = Event("window_changed")
        self.history_changed = Event("history_changed")
        self.generating_changed = Event("generating_changed")   # (on,)
        self.status = Event("status")           # (text, milliseconds shown; 0: until replaced)
        self.message = Event("message")         # (level "info" | "warning" | "error", text): a notification
        self.tempo_changed = Event("tempo_changed")             # the song's tempo or its correction
        self.song_status_changed = Event("song_status_changed")  # loading, ready, failed (core.editing.song)
        self._audio: AudioData | None = None
        self._checkpoint: CheckpointInfo | None = None
        self._skeleton = None
        self._fps = 30.0
        self._motion: np.ndarray | None = None
        self._preview: np.ndarray | None = None
        self._candidates: tuple[np.ndarray, ...] = ()
        self._candidate_index = 0
        self._pins = Pins()
        self._settings = GenerationSettings()
        self._frame = 0
        self._subframe = 0.0
        self._playing = False
        self._audible = False
        self._progress: Progress | None = None
        self._diagnostic = "none"
        self._live_pose: np.ndarray | None = None
        self._live_index: int | None = None
        self._live_status = LiveStatus()
        self._rendering: Overlays | None = None
        self._loop: tuple[float, float] | None = None
        self._window: tuple[float, float] | None = None
        self._attention: dict | None = None
        self._metrics: dict = {}
        self._history: list[HistoryEntry] = []
        self._generating = False
        self._sampling_ms: float | None = None
        self._generation_fit: dict | None = None
        self._project_path: str | None = None
        self._rig_offsets: np.ndarray | None = None
        self._song_status = SongStatus()
        self._tempo_fix: TempoCorrection | None = None
        self._song_tempo: SongTempo | None = None
        self._beat_style: str | None = None

    # --- checkpoint facts --------------------------------------------------------------------------
    @property
    def checkpoint(self) -> CheckpointInfo | None:
        return self._checkpoint

    @property
    def skeleton(self):
        return self._skeleton

    @property
    def fps(self) -> float:
        return self._fps

    @property
    def checkpoint_path(self) -> str | None:
        return None if self._checkpoint is None else self._checkpoint.path

    @property
    def model_card(self) -> str | None:
        return None if self._checkpoint is None else self._checkpoint.card

    def set_checkpoint(self, info: CheckpointInfo) -> None:
        if not info.fps > 0:
            raise ValueError(f"the model's frame rate must be positive, got {info.fps}")
        changed_skeleton = self._skeleton is not None and info.skeleton.n_joints != self._skeleton.n_joints
        self._checkpoint, self._skeleton, self._fps = info, info.skeleton, float(info.fps)
        releveled = self._relevel()
        if changed_skeleton:
            self._motion, self._candidates, self._pins, self._rig_offsets = None, (), Pins(), None
            self.motion_changed.emit()
            self.candidates_changed.emit()
            self.pins_changed.emit()
        self.checkpoint_changed.emit()
        if releveled:
            self.tempo_changed.emit()

    # --- audio -------------------------------------------------------------------------------------
    @property
    def audio(self) -> AudioData | None:
        return self._audio

    def set_audio(self, audio: AudioData | None) -> None:
        self._audio = audio
        self._song_tempo = None
        if audio is not None or self._song_status.state == "ready":
            name = Path(audio.path).name if audio is not None and audio.path else "song"
            self.set_song_status(SongStatus("ready", name) if audio is not None else SongStatus())
        self.audio_changed.emit()
        self.tempo_changed.emit()

    @property
    def song_status(self) -> SongStatus:
        return self._song_status

    def set_song_status(self, status: SongStatus) -> None:
        self._song_status = status
        self.song_status_changed.emit()

    # --- the song's tempo (core.editing.tempo): the beats every view, edit and request uses ---------------
    def _tempo_of_song(self) -> SongTempo | None:
        if self._audio is None:
            return None
        if self._song_tempo is None:
            self._song_tempo = SongTempo(self._audio, self._tempo_fix, self._beat_style)
        return self._song_tempo

    @property
    def beat_style(self) -> str | None:
        """The style the prompt names (``CheckpointConfig.style_of``, for a checkpoint that reads text): the
        song's tracked beats are at its level (``AudioData.levels``), unless the user corrected the tempo."""
        return self._beat_style

    def _relevel(self) -> bool:
        """Follow the prompt's style; True when the beats shown change with it (then ``tempo_changed`` is due)."""
        info = self._checkpoint
        text = self._settings.prompt if info is not None and info.has_text else ""
        style = info.config.style_of(text) if info is not None else None
        if style == self._beat_style:
            return False
        before, self._beat_style = self._beat_style, style
        audio = self._audio
        if audio is None or self._tempo_fix is not None or audio.beats_at(before) is audio.beats_at(style):
            return False                 # nothing shown moves (a correction keeps its own beats)
        self._song_tempo = None
        return True

    @property
    def tempo(self) -> Tempo | None:
        """The song's tempo as shown (the correction, else the tracked one); None without a song."""
        st = self._tempo_of_song()
        return None if st is None else st.tempo

    @property
    def tracked_tempo(self) -> Tempo | None:
        st = self._tempo_of_song()
        return None if st is None else st.tracked

    @property
    def tempo_correction(self) -> TempoCorrection | None:
        return self._tempo_fix

    def set_tempo_correction(self, correction: TempoCorrection | None) -> None:
        """The user's tempo for the song (None: as tracked); undoably through ``TempoCommand``."""
        if correction is not None and not isinstance(correction, TempoCorrection):
            raise TypeError(f"a tempo correction must be a TempoCorrection, got {type(correction).__name__}")
        self._tempo_fix = correction
        self._song_tempo = None
        self.tempo_changed.emit()

    @property
    def beats(self) -> np.ndarray:
        """The song's beats in seconds, corrected tempo applied (read-only); empty without a song."""
        st = self._tempo_of_song()
        return np.zeros(0) if st is None else st.beats

    @property
    def music(self):
        """The music condition requests are made with (retimed to a tempo correction), or None."""
        st = self._tempo_of_song()
        return None if st is None else st.music

    # --- motion ------------------------------------------------------------------------------------
    @property
    def motion(self) -> np.ndarray | None:
        return self._motion

    @property
    def n_frames(self) -> int:
        return 0 if self._motion is None else int(self._motion.shape[0])

    @property
    def duration(self) -> float:
        """Seconds of motion, else of audio, else the requested length."""
        if self._motion is not None:
            return self.n_frames / self._fps
        if self._audio is not None:
            return self._audio.duration
        return float(self._settings.length_s)

    @property
    def candidates(self) -> tuple[np.ndarray, ...]:
        return self._candidates

    @property
    def candidate_index(self) -> int:
        return self._candidate_index

    def motion_state(self) -> MotionState:
        return MotionState(self._motion, self._candidates, self._candidate_index)

    def restore_motion_state(self, state: MotionState) -> None:
        """Apply a whole motion state (undo/redo and new results go through here)."""
        motion = None if state.motion is None else self._checked_motion(state.motion)
        cands = tuple(self._checked_motion(c) for c in state.candidates)
        if cands and not 0 <= state.candidate_index < len(cands):
            raise ValueError(f"candidate {state.candidate_index} does not exist; there are {len(cands)}")
        self._motion, self._candidates, self._candidate_index = motion, cands, int(state.candidate_index)
        self._preview = None
        self._frame = min(self._frame, max(0, self.n_frames - 1))
        self.motion_changed.emit()
        self.candidates_changed.emit()
        self.playhead_changed.emit(self._frame)

    def _checked_motion(self, motion) -> np.ndarray:
        m = motion if isinstance(motion, np.ndarray) and not motion.flags.writeable else None
        if m is None:
            m = np.array(motion, dtype=np.float32, copy=True)
            m.setflags(write=False)   # shared by undo states and views: nobody may write into it
        if m.ndim != 3 or m.shape[2] != 3 or m.shape[0] < 1:
            raise ValueError(f"motion must be joint positions (frames, joints, 3), got shape {m.shape}")
        if self._skeleton is not None and m.shape[1] != self._skeleton.n_joints:
            raise ValueError(f"motion has {m.shape[1]} joints but the model's skeleton has "
                             f"{self._skeleton.n_joints}")
        if not np.isfinite(m).all():
            raise ValueError("motion contains NaN or infinite values")
        return m

    # --- live preview (not undoable: it is replaced by the result) ----------------------------------
    @property
    def preview(self) -> np.ndarray | None:
        return self._preview

    def set_preview(self, preview: np.ndarray | None) -> None:
        self._preview = None if preview is None else np.asarray(preview, dtype=np.float32)
        self.preview_changed.emit()

    @property
    def generating(self) -> bool:
        return self._generating

    def set_generating(self, on: bool) -> None:
        if bool(on) != self._generating:
            self._generating = bool(on)
            self.generating_changed.emit(self._generating)

    # --- pins --------------------------------------------------------------------------------------
    @property
    def pins(self) -> Pins:
        return self._pins

    def set_pins(self, pins: Pins) -> None:
        if not isinstance(pins, Pins):
            raise TypeError("pins must be a Pins object")
        self._pins = pins
        self.pins_changed.emit()

    def constraint(self):
        """The pins as the engine's ``Constraint`` for the current motion, or None."""
        if self._motion is None:
            return None
        return self._pins.constraint(self.n_frames, self._motion.shape[1], self._motion)

    # --- the rig the motion is played on -------------------------------------------------------------
    @property
    def rig_offsets(self) -> np.ndarray | None:
        """``(J, 3)`` bone offsets of the rig every shown motion is the forward kinematics of."""
        return self._rig_offsets

    def set_rig_offsets(self, offsets) -> None:
        self._rig_offsets = None if offsets is None else np.array(offsets, dtype=np.float64, copy=True)

    # --- playhead: the one frame clock every view follows ------------------------------------------
    # The display controller steps it (the song's playback, a live take, a video export); the views follow it.
    @property
    def current_frame(self) -> int:
        return self._frame

    @current_frame.setter
    def current_frame(self, frame: int) -> None:
        self.set_playhead(frame)

    @property
    def subframe(self) -> float:
        """How far past ``current_frame`` the clock is, in frames ``[0, 1)`` (smooth playback; 0 when paused)."""
        return self._subframe

    def set_playhead(self, frame: int, subframe: float = 0.0) -> None:
        """Put the clock at ``frame`` (clamped to the motion, else the song or the requested length) and
        ``subframe`` of the way to the next; ``playhead_changed`` when the frame changes, else
        ``subframe_changed`` when only the moment within it does."""
        last = max(0, (self.n_frames if self._motion is not None else round(self.duration * self._fps)) - 1)
        f = int(min(max(int(frame), 0), last))
        a = float(subframe)
        if not np.isfinite(a):
            raise ValueError(f"the subframe must be a finite fraction of a frame, got {subframe}")
        a = 0.0 if f == last else min(max(a, 0.0), 1.0 - 1e-9)
        frame_moved, moment_moved = f != self._frame, a != self._subframe
        self._frame, self._subframe = f, a
        if frame_moved:
            self.playhead_changed.emit(f)
        elif moment_moved:
            self.subframe_changed.emit()

    @property
    def current_time(self) -> float:
        return self._frame / self._fps

    @property
    def playing(self) -> bool:
        """The clock runs on the song's playback (the display controller says so)."""
        return self._playing

    @property
    def audible(self) -> bool:
        """Playing with sound (False: silently, on the wall clock)."""
        return self._audible

    def set_playing(self, playing: bool, audible: bool = True) -> None:
        playing, audible = bool(playing), bool(playing) and bool(audible)
        if (playing, audible) != (self._playing, self._audible):
            self._playing, self._audible = playing, audible
            self.playing_changed.emit(playing)

    def request_reframe(self) -> None:
        """The views show the whole dance again, as for a new dance (a project opened or restored): the camera
        finds the dancer at once, the timeline shows the dance's span."""
        self.reframe_requested.emit()

    # --- what the 3D view shows beside the motion (core.editing.display.shown) ---------------------------
    @property
    def live_pose(self) -> np.ndarray | None:
        """The live take's frame shown in place of the motion (read-only ``(J, 3)``), or None."""
        return self._live_pose

    @property
    def live_index(self) -> int | None:
        """Which frame of the live take ``live_pose`` is, or None."""
        return self._live_index

    def set_live_frame(self, index: int | None, pose=None) -> None:
        """Show frame ``index`` of a live take (``pose`` ``(J, 3)``) in place of the motion; None: the motion
        again. Stepped by the display controller's clock on the take's audio clock."""
        if index is None:
            if self._live_pose is None:
                return
            self._live_pose, self._live_index = None, None
        else:
            p = np.array(pose, dtype=np.float64, copy=True)
            if p.ndim != 2 or p.shape[1] != 3 or (self._skeleton is not None and p.shape[0] != self._skeleton.n_joints):
                raise ValueError(f"a live frame must be one pose (joints, 3) of the model's skeleton, got {p.shape}")
            if not np.isfinite(p).all():
                raise ValueError("a live frame contains NaN or infinite values")
            p.setflags(write=False)
            self._live_pose, self._live_index = p, int(index)
        self.live_pose_changed.emit()

    @property
    def rendering(self) -> Overlays | None:
        """The overlays of the video being rendered (the view then shows the motion itself, neither a preview nor
        a live take), or None: the window's own view."""
        return self._rendering

    def set_rendering(self, overlays: Overlays | None) -> None:
        if overlays is not None and not isinstance(overlays, Overlays):
            raise TypeError(f"a video's overlays must be Overlays, got {type(overlays).__name__}")
        if overlays != self._rendering:
            self._rendering = overlays
            self.rendering_changed.emit()

    @property
    def diagnostic(self) -> str:
        """What the bones are coloured by: one of ``core.editing.display.DIAGNOSTICS``."""
        return self._diagnostic

    def set_diagnostic(self, name: str) -> None:
        if name not in DIAGNOSTICS:
            raise ValueError(f"unknown diagnostic {name!r}; choose one of {', '.join(DIAGNOSTICS)}")
        self._diagnostic = name
        self.diagnostic_changed.emit()

    def announce_skeleton(self, skeleton) -> None:
        """The skeleton a checkpoint being loaded will have (read from its config at once), for the 3D view to draw
        its rest pose before the model is loaded; nothing is stored (``skeleton`` stays None until then)."""
        self.skeleton_announced.emit(skeleton)

    # --- the sampling run's progress and the live input (shown by the status bar and the Live panel) --------
    @property
    def progress(self) -> Progress | None:
        return self._progress

    def set_progress(self, progress: Progress | None) -> None:
        if progress is not None and not isinstance(progress, Progress):
            raise TypeError(f"progress must be a Progress, got {type(progress).__name__}")
        if progress != self._progress:
            self._progress = progress
            self.progress_changed.emit()

    @property
    def live_status(self) -> LiveStatus:
        return self._live_status

    def set_live_status(self, status: LiveStatus) -> None:
        if not isinstance(status, LiveStatus):
            raise TypeError(f"the live input's status must be a LiveStatus, got {type(status).__name__}")
        if status != self._live_status:
            self._live_status = status
            self.live_status_changed.emit()

    # --- settings ----------------------------------------------------------------------------------
    @property
    def settings(self) -> GenerationSettings:
        """A copy: changing it changes nothing until it is handed to :meth:`set_settings`."""
        return dataclasses.replace(self._settings)

    def set_settings(self, settings: GenerationSettings) -> None:
        """Validate (``GenerationSettings``' own checks run again on a copy), store, notify."""
        if not isinstance(settings, GenerationSettings):
            raise TypeError(f"settings must be GenerationSettings, got {type(settings).__name__}")
        self._settings = dataclasses.replace(settings)
        releveled = self._relevel()
        self.settings_changed.emit()
        if releveled:
            self.tempo_changed.emit()

    def update_settings(self, **changes) -> None:
        """``set_settings(settings.replaced(**changes))``: an unknown name or a bad value is refused."""
        self.set_settings(self._settings.replaced(**changes))

    # --- regions (seconds) ---------------------------------------------------------------------------
    @property
    def loop(self) -> tuple[float, float] | None:
        return self._loop

    def set_loop(self, start: float | None, end: float | None = None) -> None:
        self._loop = _region(start, end)
        self.loop_changed.emit()

    @property
    def window(self) -> tuple[float, float] | None:
        return self._window

    def set_window(self, start: float | None, end: float | None = None) -> None:
        self._window = _region(start, end)
        self.window_changed.emit()

    def frames_of(self, region: tuple[float, float] | None) -> tuple[int, int] | None:
        """A region in seconds as frames ``start:stop`` clipped to the motion, or ``None`` if empty."""
        if region is None or self._motion is None:
            return None
        a = int(np.clip(round(region[0] * self._fps), 0, self.n_frames))
        b = int(np.clip(round(region[1] * self._fps), 0, self.n_frames))
        return (a, b) if b > a else None

    # --- results of the last generation -------------------------------------------------------------
    @property
    def attention(self) -> dict | None:
        """``{"windows": [...], "strides": {...}, "n_frames": N}`` or None."""
        return self._attention

    def set_attention(self, attention: dict | None) -> None:
        self._attention = attention
        self.attention_changed.emit()

    @property
    def metrics(self) -> dict:
        return self._metrics

    def set_metrics(self, metrics: dict) -> None:
        self._metrics = dict(metrics)
        self.metrics_changed.emit()

    @property
    def sampling_ms(self) -> float | None:
        """Mean milliseconds per denoising step of the last run, or None before one."""
        return self._sampling_ms

    def set_sampling_ms(self, ms: float | None) -> None:
        self._sampling_ms = None if ms is None else float(ms)

    @property
    def generation_fit(self) -> dict | None:
        """The last generated motion's own bone-length std and the rig's fitting error (``core.rig.on_rig``,
        metres), or None before one (a restored or imported motion is already the rig)."""
        return self._generation_fit

    def set_generation_fit(self, fit: dict | None) -> None:
        self._generation_fit = None if fit is None else dict(fit)

    @property
    def history(self) -> list[HistoryEntry]:
        return list(self._history)

    def add_history(self, entry: HistoryEntry) -> None:
        self._history = bounded(self._history + [entry])
        self.history_changed.emit()

    def replace_history(self, entries: list[HistoryEntry]) -> None:
        self._history = bounded(entries)
        self.history_changed.emit()

    # --- project file and messages -------------------------------------------------------------------
    @property
    def project_path(self) -> str | None:
        return self._project_path

    def set_project_path(self, path: str | None) -> None:
        self._project_path = None if path is None else str(path)

    def notify(self, text: str, level: str = "info") -> None:
        self.message.emit(level, text)

    def show_status(self, text: str, ms: int = 5000) -> None:
        self.status.emit(text, int(ms))
