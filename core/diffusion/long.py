"""Sequences longer than the model's window: overlapping windows, each pinned to the previous one.

Every window has ``window`` frames (the length the model was trained on); consecutive windows share at least
``overlap`` frames, and the shared frames of the new window are pinned (all slots) to what the previous
window produced, so the seam is continuous by construction. The last window is moved back to end exactly at
the requested length (it then shares more than ``overlap`` frames, all pinned). Each window is generated
recentred: the root's horizontal position at the window's first frame is subtracted from everything the
window is given (pins, warm start) and added back to what it returns, since the model was trained on crops
that start near the origin. Only one window's tensors are alive at a time; the output is filled in place.
"""
from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Generator
from dataclasses import dataclass

import numpy as np

from core.constraints import Constraint
from core.features.audio import AUDIO_FPS
from core.motion_repr import Normalizer, features_to_positions, positions_to_features

from .sampler import (
    Deferred,
    SampleRequest,
    SampleResult,
    SampleStep,
    check_precision,
    planted,
    sample_stream,
    validate_request,
)
from .schedule import NoiseSchedule

MOTION_FPS = 30.0


@dataclass
class LongProgress:
    window: int                # 0-based window number
    n_windows: int
    start_frame: int           # first frame of the window in the full sequence
    n_frames: int              # frames in the window
    step: SampleStep           # the window's step; ``preview`` is in world coordinates (recentring undone)
    window_positions: np.ndarray | None = None   # (B, n_frames, J, 3) world positions, on the window's last step


def window_starts(n_frames: int, window: int, overlap: int) -> list[int]:
    """First frame of each window; all windows are ``window`` long, the last one ends at ``n_frames``."""
    if n_frames <= window:
        return [0]
    stride = window - overlap
    starts = list(range(0, n_frames - window, stride))
    starts.append(n_frames - window)
    return starts


def _mel_slice(music: np.ndarray, start: int, n: int, fps: float, audio_fps: float) -> np.ndarray:
    off = int(round(start * audio_fps / fps))
    length = max(1, int(round(n * audio_fps / fps)))
    part = music[off:off + length]
    if part.shape[0] == 0:
        raise ValueError(f"SampleRequest.music ends at {music.shape[0] / audio_fps:.2f} s, before the motion window "
                         f"starting at {start / fps:.2f} s; give music as long as the motion")
    return part


def generate_long(model, schedule: NoiseSchedule, normalizer: Normalizer, request: SampleRequest,
                  window: int = 240, overlap: int = 60, progress: Callable[[LongProgress], None] | None = None,
                  device="cpu", fps: float = MOTION_FPS, audio_fps: float = AUDIO_FPS, precision: str = "fp32"
                  ) -> Generator[LongProgress, None, SampleResult]:
    """Validate now; return a generator yielding :class:`LongProgress` per step and returning the stitched
    :class:`SampleResult` (``n_steps`` counts the steps of all windows). ``progress`` is also called per step."""
    if not isinstance(window, int) or window < 2:
        raise ValueError(f"window must be an integer >= 2 frames, got {window!r}")
    if not isinstance(overlap, int) or not 1 <= overlap < window:
        raise ValueError(f"overlap must be an integer in [1, window - 1 = {window - 1}], got {overlap!r}")
    if normalizer.n_features % 3:
        raise ValueError(f"the normaliser has {normalizer.n_features} features, not a multiple of 3")
    validate_request(request, normalizer.n_features // 3)
    check_precision(precision)
    return _long(model, schedule, normalizer, request, window, overlap, progress, device, fps, audio_fps, precision)


def _moved_preview(step: SampleStep, offset: np.ndarray) -> np.ndarray:
    return step.preview + offset[:, None, None, :].astype(np.float32)


def _window_seed(seed: int, w: int) -> int:
    if w == 0:
        return int(seed)      # a request that fits one window gives exactly what sample() gives
    return int(np.random.SeedSequence([int(seed), w, 0x10A6]).generate_state(1, dtype=np.uint32)[0])


def _long(model, schedule, normalizer, r: SampleRequest, window, overlap, progress, device, fps, audio_fps,
          precision):
    n, b, j = r.n_frames, r.settings.candidates, normalizer.n_features // 3
    starts = window_starts(n, window, overlap)
    out = np.zeros((b, n, j, 3), dtype=np.float32)
    done = 0                  # frames of ``out`` already generated
    total_steps = 0
    for w, s in enumerate(starts):
        e = min(s + window, n)
        length = e - s
        offset = np.zeros((b, 3))
        constraint = r.constraint.slice(s, e) if r.constraint is not None else None
        if w > 0:
            offset[:, [0, 2]] = out[:, s, 0, [0, 2]]
            pin = np.zeros((length, j), dtype=bool)
            pin[:done - s] = True
            values = np.zeros((b, length, j, 3))
            values[:, :done - s] = out[:, s:done]
            seam = Constraint(pin, values)
            constraint = seam if constraint is None else constraint.merge(seam)
        world = constraint                  # pins in world coordinates, re-imposed exactly after stitching
        if constraint is not None:
            constraint = constraint.translated(-offset)
        warm = None
        if r.warm_start is not None:
            ws = np.asarray(r.warm_start, dtype=np.float64)[..., s:e, :, :]
            warm = np.broadcast_to(ws, (b, length, j, 3)) - offset[:, None, None, :]
        sub = dataclasses.replace(
            r, n_frames=length, settings=r.settings.replaced(seed=_window_seed(r.settings.seed, w)), constraint=constraint, warm_start=warm,
            seam=max(0, done - s) if w > 0 else r.seam,
            music=None if r.music is None else _mel_slice(np.asarray(r.music), s, length, fps, audio_fps),
            rhythm=None if r.rhythm is None else np.asarray(r.rhythm)[s:e], plant_feet=None)
        gen = sample_stream(model, schedule, normalizer, sub, device, precision)
        try:
            while True:
                step = next(gen)
                moved = Deferred(functools.partial(_moved_preview, step, offset))
                report = LongProgress(w, len(starts), s, length, dataclasses.replace(step, preview=moved))
                if step.index == step.total - 1:
                    pending = report
                    break
                if progress is not None:
                    progress(report)
                yield report
            try:
                next(gen)
                raise RuntimeError("the window sampler yielded more steps than it announced")
            except StopIteration as stop:
                result: SampleResult = stop.value
        finally:
            gen.close()
        placed = result.positions.astype(np.float64) + offset[:, None, None, :]
        if world is not None:
            # The window ran in float32 around the recentred origin; substitute the known world features so
            # pins stay exact however far from the origin the dancer has travelled.
            known = world.features()
            feats = np.where(world.feature_mask(), known, positions_to_features(placed))
            placed = features_to_positions(feats)
        out[:, s:e] = placed.astype(np.float32)
        done = e
        total_steps += result.n_steps
        pending.window_positions = out[:, s:e].copy()
        del gen, result, sub, constraint, warm, world, placed
        if progress is not None:
            progress(pending)
        yield pending
    if r.plant_feet is not None:         # once over the stitched dance: a contact may span two windows
        out = planted(out, r.plant_feet, r.constraint)
    return SampleResult(positions=out, features=positions_to_features(out).astype(np.float32),
                        n_steps=total_steps, seed=int(r.settings.seed))
