"""What ``mofusion eval`` measures: :class:`EvalItem`, one motion with its music; :func:`spread` picks a
few of them across songs.

Beats are seconds from the motion's frame 0; an item's mel window starts at song mel frame
``round(music_start * 31.25)`` and covers the motion (``mel_frames_for``), exactly as the model is conditioned.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from core.evaluation.errors import EvaluationError
from core.features.audio import AUDIO_FPS, mel_frames_for
from core.motion_repr import floor_offset
from core.skeleton import SMPL22, Skeleton


@dataclass
class EvalItem:
    """One motion to evaluate (real, or generated in folder mode) with the music it belongs to.

    ``positions`` ``(N, J, 3)`` float32 world positions; ``beats`` music beat times in seconds from frame 0
    (empty when unknown); ``mel`` ``(mel_frames_for(N), 80)`` log-Mel aligned with frame 0 (None when unknown);
    ``group`` names the input a sample was generated for (folder mode: samples of one input share it).
    """

    name: str
    positions: np.ndarray
    fps: float = 30.0
    skeleton: Skeleton = SMPL22
    beats: np.ndarray = field(default_factory=lambda: np.zeros(0))
    mel: np.ndarray | None = None
    music_start: float = 0.0
    song: str | None = None
    audio: str | None = None
    group: str | None = None
    clip: str | None = None
    mirrored: bool = False

    def __post_init__(self):
        p = np.asarray(self.positions, dtype=np.float32)
        if p.ndim != 3 or p.shape[2] != 3 or p.shape[1] != self.skeleton.n_joints:
            raise EvaluationError(f"{self.name}: positions must be (frames, {self.skeleton.n_joints}, 3) on "
                                  f"skeleton {self.skeleton.name!r}, got {p.shape}")
        if not np.isfinite(p).all():
            raise EvaluationError(f"{self.name}: positions contain NaN or infinite values")
        self.positions = p
        b = np.sort(np.asarray(self.beats, dtype=np.float64).reshape(-1))
        self.beats = b[(b >= 0) & (b < self.n_frames / self.fps)]

    @property
    def n_frames(self) -> int:
        return int(self.positions.shape[0])

    @property
    def has_beats(self) -> bool:
        return self.beats.size > 0

    def cropped(self, n_frames: int) -> EvalItem:
        """The first ``n_frames`` frames (beats and mel cut to match)."""
        n = min(int(n_frames), self.n_frames)
        if n == self.n_frames:
            return self
        mel = None if self.mel is None else self.mel[:mel_frames_for(n, self.fps)]
        return replace(self, positions=self.positions[:n], mel=mel, beats=self.beats)

    def recentred(self) -> EvalItem:
        """Root at x = z = 0 on frame 0, as the model's training crops (no metric depends on it)."""
        return replace(self, positions=self.positions - floor_offset(self.positions[0, 0]))


def mel_frame_shift(music_start: float) -> float:
    """Seconds from the mel window's first frame (song frame ``round(start * 31.25)``) to motion frame 0."""
    return float(music_start) - round(float(music_start) * AUDIO_FPS) / AUDIO_FPS


def spread(items: list[EvalItem], n: int) -> list[EvalItem]:
    """``n`` items taken round-robin over their songs (each song's items in their order), so that a short
    evaluation still covers every song: the first ``n`` of a corpus would all be one song or one clip."""
    by_song: dict[str, list[EvalItem]] = {}
    for it in items:
        by_song.setdefault(it.song or "", []).append(it)
    queues = [list(v) for v in by_song.values()]
    out: list[EvalItem] = []
    while len(out) < n and any(queues):
        for q in queues:
            if q and len(out) < n:
                out.append(q.pop(0))
    return out
