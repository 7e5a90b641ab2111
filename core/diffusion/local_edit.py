"""Regenerate only the frames a pin edit touches: edits cost what they change, not the dance's length.

A pin edit changes what is wanted at a few frames. :func:`plan_windows` turns those frames into windows: each
run of changed frames grown by ``context`` frames on both sides (the motion around a new keyframe has to move
to reach it), runs that come close merged, long runs cut into pieces of at most ``max_frames``. Each window
is then sampled on its own (:func:`edit_stream`), with

* the pins that fall inside it,
* ``seam`` frames at each end that lie inside the motion pinned to the current motion, so the new frames
  join their neighbours (with the ``propagate`` enforcement the correction there fades into the window
  instead of jumping), and
* the song from the window's own start.

Frames outside the windows, seams included, are copied from the current motion: unchanged bit for bit.
Windows run one after another; a window that starts inside the frames an earlier one redrew is pinned to
what that one produced. Progress comes as :class:`core.diffusion.long.LongProgress` (one window at a time),
so a consumer that shows long generations shows edits too.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Callable, Generator
from dataclasses import dataclass, field

import numpy as np

from core.constraints import Constraint
from core.motion_repr import positions_to_features

from .long import LongProgress
from .sampler import SampleRequest, SampleResult

CONTEXT_S = 1.5       # seconds redrawn on each side of the changed frames
SEAM_FRAMES = 8       # frames at each end of a window pinned to the current motion


@dataclass
class EditResult(SampleResult):
    """A :class:`SampleResult` of the whole motion, with the frame ranges that were redrawn (seams excluded)."""

    regions: list[tuple[int, int]] = field(default_factory=list)


def plan_windows(changed, context: int, seam: int = SEAM_FRAMES, max_frames: int = 360,
                 merge_gap: int | None = None) -> list[tuple[int, int]]:
    """Windows ``[(start, end)]`` (seams included) covering the ``changed`` frames ``(N,)`` bool.

    Every changed frame lies at least ``context`` frames inside its window, or at the motion's edge. Windows
    never exceed ``max_frames``; a longer run of changes is cut into consecutive windows that overlap by
    ``2 * seam`` frames, so each one's seam rests on frames its predecessor redrew."""
    changed = np.asarray(changed, dtype=bool)
    if changed.ndim != 1:
        raise ValueError(f"changed frames must be a (frames,) bool array, got shape {changed.shape}")
    n = changed.shape[0]
    if context < 0 or seam < 0:
        raise ValueError(f"context and seam must be non-negative, got {context} and {seam}")
    if max_frames < 4 * seam + 2:
        raise ValueError(f"max_frames {max_frames} is too short for seams of {seam} frames")
    if not changed.any():
        return []
    gap = 2 * (context + seam) if merge_gap is None else merge_gap
    idx = np.flatnonzero(changed)
    runs, start, prev = [], idx[0], idx[0]
    for i in idx[1:]:
        if i - prev > gap:
            runs.append((start, prev + 1))
            start = i
        prev = i
    runs.append((start, prev + 1))
    out = []
    for a, b in runs:
        s, e = max(0, a - context - seam), min(n, b + context + seam)
        if e - s <= max_frames:
            out.append((int(s), int(e)))
            continue
        w = s
        while True:
            end = min(e, w + max_frames)
            out.append((int(w), int(end)))
            if end >= e:
                break
            w = end - 2 * seam
    return out


def _seam_pins(current: np.ndarray, s: int, e: int, n: int, seam: int) -> Constraint | None:
    """Pins holding the window's first / last ``seam`` frames at ``current`` ``(K, N, J, 3)``."""
    length = e - s
    mask = np.zeros((length, current.shape[2]), dtype=bool)
    if s > 0:
        mask[:min(seam, length)] = True
    if e < n:
        mask[max(0, length - seam):] = True
    if not mask.any():
        return None
    return Constraint(mask, current[:, s:e].astype(np.float64))


def edit_stream(stream: Callable[[SampleRequest], Generator], make_request: Callable[..., SampleRequest],
                motion: np.ndarray, windows: list[tuple[int, int]], constraint: Constraint | None = None,
                seam: int = SEAM_FRAMES, warm_start: bool = False, fps: float = 30.0
                ) -> Generator[LongProgress, None, EditResult]:
    """Redraw ``windows`` of ``motion`` ``(N, J, 3)``; yields :class:`LongProgress`, returns an :class:`EditResult`.

    ``make_request(n_frames, music_start_seconds, constraint, warm_start)`` builds the window's request (with
    the caller's sampler, guidance, seed, candidates and conditioning); ``stream(request)`` runs it (e.g.
    ``Pipeline.stream``). ``constraint`` holds the pins of the whole motion. With ``warm_start`` each window
    starts from the current motion's frames (SDEdit) instead of noise."""
    base = np.asarray(motion, dtype=np.float32)
    if base.ndim != 3 or base.shape[2] != 3:
        raise ValueError(f"the motion must be (frames, joints, 3), got shape {base.shape}")
    n = base.shape[0]
    if constraint is not None and constraint.mask.shape != base.shape[:2]:
        raise ValueError(f"the pins cover {constraint.mask.shape} (frames, joints) but the motion is {base.shape[:2]}")
    for s, e in windows:
        if not 0 <= s < e <= n:
            raise ValueError(f"window {s}-{e} lies outside the motion's {n} frames")
    if not windows:
        raise ValueError("no window to redraw: the edit changed no frame")
    return _edit(stream, make_request, base, list(windows), constraint, int(seam), bool(warm_start), float(fps))


def _edit(stream, make_request, base, windows, constraint, seam, warm_start, fps):
    n = base.shape[0]
    current = None           # (K, N, J, 3) once the first window has told how many candidates there are
    regions: list[tuple[int, int]] = []
    total_steps, seed = 0, 0
    for w, (s, e) in enumerate(windows):
        cur = base[None] if current is None else current
        pins = constraint.slice(s, e) if constraint is not None else None
        seams = _seam_pins(cur, s, e, n, seam)
        if seams is not None:
            if pins is not None and pins.values.ndim == 3 and seams.values.shape[0] > 1:
                pins = Constraint(pins.mask, np.broadcast_to(pins.values, seams.values.shape).copy())
            pins = seams if pins is None else pins.merge(seams)
        warm = cur[:, s:e] if warm_start else None
        if warm is not None and warm.shape[0] == 1:
            warm = warm[0]
        request = make_request(e - s, s / fps, pins, warm)
        gen = stream(request)
        try:
            while True:
                try:
                    report = next(gen)
                except StopIteration as stop:
                    result = stop.value
                    break
                yield _as_window(report, w, len(windows), s)
        finally:
            gen.close()
        pos = np.asarray(result.positions, dtype=np.float32)
        if current is None:
            current = np.repeat(base[None], pos.shape[0], axis=0)
        a = s + (seam if s > 0 else 0)
        b = e - (seam if e < n else 0)
        if b > a:
            current[:, a:b] = pos[:, a - s:b - s]
            regions.append((a, b))
        total_steps += int(result.n_steps)
        seed = int(result.seed)
    out = current
    return EditResult(positions=out, features=positions_to_features(out).astype(np.float32), n_steps=total_steps,
                      seed=seed, regions=_merged(regions))


def _as_window(report, w: int, n_windows: int, s: int) -> LongProgress:
    """A window's step (or a long window's own progress) as progress of the edit."""
    if isinstance(report, LongProgress):
        return dataclasses.replace(report, window=w, n_windows=n_windows, start_frame=s + report.start_frame)
    return LongProgress(w, n_windows, s, int(report.preview.shape[1]), report)


def _merged(regions: list[tuple[int, int]]) -> list[tuple[int, int]]:
    out: list[list[int]] = []
    for a, b in sorted(regions):
        if out and a <= out[-1][1]:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    return [(a, b) for a, b in out]
