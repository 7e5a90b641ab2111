"""The editor's one data model: song, motion, candidates, pins, settings and playhead. It knows no view.

Views and controllers subscribe to its signals; every setter validates, stores and notifies. Arrays handed
in are copied, arrays handed out are the model's own (treat them as read-only), so a view can never change
the data behind the model's back and the worker thread never shares an array with the GUI.

The data itself (pins, generation settings) is ``core.editing``'s Qt-free model; this class is its Qt face:
it stores the current values and emits a signal when one changes. The motion shown is always playable by
the project's rig (``rig_offsets``: one offset per bone), so the BVH, the NPZ and the video are this motion.
"""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np
from PySide6.QtCore import QObject, Signal

from core.editing.pins import JOINT_GROUPS, Pin, Pins  # noqa: F401 (re-exported for the views)
from core.editing.settings import ENFORCEMENTS, SAMPLERS, GenerationSettings  # noqa: F401

HISTORY_LIMIT = 50


@dataclass(frozen=True, eq=False)
class MotionState:
    """What a motion edit replaces, for undo: the motion, its candidates and which one is shown."""

    motion: np.ndarray | None
    candidates: tuple[np.ndarray, ...] = ()
    candidate_index: int = 0


@dataclass(eq=False)
class HistoryEntry:
    """One generated variation: its motion and the settings that made it."""

    label: str
    seed: int
    settings: dict
    motion: np.ndarray | None = field(default=None, repr=False)
    timestamp: float = field(default_factory=time.time)
    ms_per_step: float = 0.0


@dataclass
class AudioData:
    path: str | None
    samples: np.ndarray            # mono float32 at ``sr``, for playback and the waveform
    sr: int
    beats: np.ndarray              # seconds
    music: object = field(default=None, repr=False)   # core.pipeline.MusicCondition for conditioning

    @property
    def duration(self) -> float:
        return len(self.samples) / float(self.sr)


class ProjectModel(QObject):
    """The project being edited. Setters clamp or validate, store, then emit; nothing here draws."""

    audio_changed = Signal()
    checkpoint_changed = Signal()
    motion_changed = Signal()
    preview_changed = Signal()
    pins_changed = Signal()
    playhead_changed = Signal(int)
    candidates_changed = Signal()
    settings_changed = Signal()
    attention_changed = Signal()
    metrics_changed = Signal()
    loop_changed = Signal()
    window_changed = Signal()
    history_changed = Signal()
    generating_changed = Signal(bool)
    status = Signal(str)                 # transient status-bar text
    message = Signal(str, str)           # (level "info" | "warning" | "error", text): a notification

    def __init__(self, parent: QObject | None = None):
        super().__init__(parent)
        self._audio: AudioData | None = None
        self._skeleton = None
        self._fps = 30.0
        self._checkpoint_path: str | None = None
        self._model_card: str | None = None
        self._motion: np.ndarray | None = None
        self._preview: np.ndarray | None = None
        self._candidates: tuple[np.ndarray, ...] = ()
        self._candidate_index = 0
        self._pins = Pins()
        self._settings = GenerationSettings()
        self._frame = 0
        self._loop: tuple[float, float] | None = None
        self._window: tuple[float, float] | None = None
        self._attention: dict | None = None
        self._metrics: dict = {}
        self._history: list[HistoryEntry] = []
        self._generating = False
        self._project_path: str | None = None
        self._rig_offsets: np.ndarray | None = None

    # --- checkpoint facts --------------------------------------------------------------------------
    @property
    def skeleton(self):
        return self._skeleton

    @property
    def fps(self) -> float:
        return self._fps

    @property
    def checkpoint_path(self) -> str | None:
        return self._checkpoint_path

    @property
    def model_card(self) -> str | None:
        return self._model_card

    def set_checkpoint(self, path: str | None, skeleton, fps: float, card: str | None) -> None:
        if not fps > 0:
            raise ValueError(f"the model's frame rate must be positive, got {fps}")
        changed_skeleton = self._skeleton is not None and skeleton.n_joints != self._skeleton.n_joints
        self._checkpoint_path, self._skeleton, self._fps, self._model_card = path, skeleton, float(fps), card
        if changed_skeleton:
            self._motion, self._candidates, self._pins, self._rig_offsets = None, (), Pins(), None
            self.motion_changed.emit()
            self.candidates_changed.emit()
            self.pins_changed.emit()
        self.checkpoint_changed.emit()

    # --- audio -------------------------------------------------------------------------------------
    @property
    def audio(self) -> AudioData | None:
        return self._audio

    def set_audio(self, audio: AudioData | None) -> None:
        self._audio = audio
        self.audio_changed.emit()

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

    # --- playhead ----------------------------------------------------------------------------------
    @property
    def current_frame(self) -> int:
        return self._frame

    @current_frame.setter
    def current_frame(self, frame: int) -> None:
        last = max(0, (self.n_frames if self._motion is not None else round(self.duration * self._fps)) - 1)
        f = int(min(max(int(frame), 0), last))
        if f != self._frame:
            self._frame = f
            self.playhead_changed.emit(f)

    @property
    def current_time(self) -> float:
        return self._frame / self._fps

    def current_pose(self) -> np.ndarray | None:
        return None if self._motion is None else self._motion[min(self._frame, self.n_frames - 1)]

    # --- settings ----------------------------------------------------------------------------------
    @property
    def settings(self) -> GenerationSettings:
        return self._settings

    def set_settings(self, settings: GenerationSettings) -> None:
        self._settings = dataclasses.replace(settings)
        self.settings_changed.emit()

    # --- regions (seconds) ---------------------------------------------------------------------------
    @property
    def loop(self) -> tuple[float, float] | None:
        return self._loop

    def set_loop(self, start: float | None, end: float | None = None) -> None:
        self._loop = None if start is None or end is None or not end > start else (float(start), float(end))
        self.loop_changed.emit()

    @property
    def window(self) -> tuple[float, float] | None:
        return self._window

    def set_window(self, start: float | None, end: float | None = None) -> None:
        self._window = None if start is None or end is None or not end > start else (float(start), float(end))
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
        """``{"maps": [per-step {level: (H, Nq, La)}], "strides": {...}, "n_frames": N}`` or None."""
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
    def history(self) -> list[HistoryEntry]:
        return list(self._history)

    def add_history(self, entry: HistoryEntry) -> None:
        self._history = (self._history + [entry])[-HISTORY_LIMIT:]
        self.history_changed.emit()

    def replace_history(self, entries: list[HistoryEntry]) -> None:
        self._history = list(entries)[-HISTORY_LIMIT:]
        self.history_changed.emit()

    # --- project file --------------------------------------------------------------------------------
    @property
    def project_path(self) -> str | None:
        return self._project_path

    def set_project_path(self, path: str | None) -> None:
        self._project_path = path

    def notify(self, text: str, level: str = "info") -> None:
        self.message.emit(level, text)
