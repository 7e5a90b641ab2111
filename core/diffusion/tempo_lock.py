"""Tempo-locked generation: the dance is made at its style's own tempo and put back on the song's clock.

A model trained on 40 minutes of ballroom has heard few tempi; a song at 180 BPM is far from all of them. With
tempo lock the song is first warped, beat by beat, to the style's reference tempo (the median tempo of the
training dances of that style, from the same beat tracker the app uses; :func:`style_tempi`), the dance is
generated there, and the result is warped back onto the song's clock. The dance then speeds up and slows down
with the music, within a song too, by construction. Pins go through the same time map, and are exact again
after the warp back.

The time map: the song's local tempo from its beat intervals (a running median over :data:`SMOOTH_BEATS`
beats, so the tracker's jitter does not shake the dance), the rate ``song tempo / reference`` clipped to
:data:`RATE_RANGE` (a dancer does not dance a waltz three times as fast; an octave error of the tracker stays
within it), and reference time ``tau(s) = integral rate(s) ds``: a song at twice the reference tempo is heard
twice as slowly at reference time, and the dance made there is played twice as fast on the song. Music and rhythm are read at the song times
of the reference frames, as tempo augmentation read them in training (mel frames interpolated).
"""
from __future__ import annotations

import dataclasses
import functools
from collections.abc import Generator
from dataclasses import dataclass

import numpy as np

from core.constraints import Constraint

from .sampler import Deferred, SampleRequest, SampleResult, SampleStep, on_character, planted

RATE_RANGE = (0.6, 1.6)
SMOOTH_BEATS = 9
MIN_BEATS = 4


class TempoLockError(ValueError):
    """A tempo lock that cannot be made for this song or request."""


@dataclass(frozen=True)
class TimeMap:
    """One window's map between its song frames and the reference frames it is generated at."""

    song_times: np.ndarray     # (N_ref,) song seconds from the window's start heard at each reference frame
    rates: np.ndarray          # (N_ref,) song seconds per reference second there (< 1: the song is faster)
    ref_frames: np.ndarray     # (N,) the fractional reference frame of each song frame
    fps: float

    @property
    def n_ref(self) -> int:
        return int(self.song_times.shape[0])

    def song_frames_of_ref(self) -> np.ndarray:
        """(N_ref,) the fractional song frame of each reference frame."""
        return self.song_times * self.fps

    def back(self, positions: np.ndarray) -> np.ndarray:
        """``(B, N_ref, J, 3)`` at reference time -> ``(B, N, J, 3)`` on the song's clock."""
        return resample_frames(positions, self.ref_frames, axis=1).astype(np.float32)

    def window(self, start: int, n_frames: int) -> tuple[int, TimeMap]:
        """The part of the map that covers reference frames ``start .. start + n_frames - 1`` (a window of a long
        request): the first song frame heard in it, and the map of the song frames heard in it, its song times
        counted from that frame. The last window also takes the song's end, heard after the last whole
        reference frame."""
        end = start + n_frames - 1 if start + n_frames < self.n_ref else np.inf
        inside = np.flatnonzero((self.ref_frames >= start - 1e-6) & (self.ref_frames <= end + 1e-6))
        a, b = int(inside[0]), int(inside[-1]) + 1
        return a, TimeMap(song_times=self.song_times[start:start + n_frames] - a / self.fps,
                          rates=self.rates[start:start + n_frames], ref_frames=self.ref_frames[a:b] - start,
                          fps=self.fps)


def local_rates(beats, times, ref_bpm: float, rate_range=RATE_RANGE) -> np.ndarray:
    """``song tempo / ref_bpm`` at each time (seconds on the song's clock), from the beats' running-median
    interval, clipped to ``rate_range``; 1 everywhere with fewer than :data:`MIN_BEATS` beats."""
    b = np.unique(np.asarray(beats, dtype=np.float64))
    b = b[np.isfinite(b)]
    t = np.asarray(times, dtype=np.float64)
    if b.size < MIN_BEATS or not ref_bpm > 0:
        return np.ones_like(t)
    med = running_median(np.diff(b), SMOOTH_BEATS // 2)
    mid = 0.5 * (b[1:] + b[:-1])
    rate = (60.0 / med) / float(ref_bpm)
    return np.clip(np.interp(t, mid, rate), *rate_range)


def running_median(d: np.ndarray, half: int) -> np.ndarray:
    """The median of ``d[i - half : i + half + 1]`` (cut at the ends) at each ``i``: one vectorised median over the
    whole windows, a loop only over the ``2 * half`` cut ones (a request's time map reads every beat of the song:
    the per-beat loop took 25 ms per call for a 2.5-minute song, twice per tempo-locked request)."""
    d = np.asarray(d, dtype=np.float64)
    n, w = d.size, 2 * half + 1
    out = np.empty(n)
    if n >= w:
        out[half:n - half] = np.median(np.lib.stride_tricks.sliding_window_view(d, w), axis=1)
    for i in (*range(min(half, n)), *range(max(half, n - half), n)):
        out[i] = np.median(d[max(0, i - half):i + half + 1])
    return out


def time_map(beats, start_s: float, n_frames: int, fps: float, ref_bpm: float, rate_range=RATE_RANGE) -> TimeMap:
    """The map of ``n_frames`` song frames from song time ``start_s`` (beats on the song's clock)."""
    if n_frames < 1 or not fps > 0:
        raise TempoLockError(f"a time map needs frames >= 1 and fps > 0, got {n_frames}, {fps}")
    sub = 8                                                   # integrate the rate on a grid 8x finer than frames
    grid = np.arange((n_frames - 1) * sub + 1) / (fps * sub)  # song seconds from the start
    # a song twice the reference tempo has its beats twice as often: each song second is two reference seconds
    rate = local_rates(beats, start_s + grid, ref_bpm, rate_range)
    tau = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(grid))])
    n_ref = int(np.floor(tau[-1] * fps + 1e-9)) + 1
    song_times = np.interp(np.arange(n_ref) / fps, tau, grid)
    heard = 1.0 / local_rates(beats, start_s + song_times, ref_bpm, rate_range)
    return TimeMap(song_times=song_times, rates=heard, ref_frames=tau[::sub] * fps, fps=float(fps))


def resample_frames(x: np.ndarray, frames: np.ndarray, axis: int) -> np.ndarray:
    """``x`` at fractional indices along ``axis`` (linear between neighbours, held at the ends)."""
    x = np.asarray(x)
    n = x.shape[axis]
    f = np.clip(np.asarray(frames, dtype=np.float64), 0, n - 1)
    i0 = np.floor(f).astype(np.int64)
    i1 = np.minimum(i0 + 1, n - 1)
    shape = [1] * x.ndim
    shape[axis] = f.size
    w = (f - i0).reshape(shape)
    return np.take(x, i0, axis=axis) * (1 - w) + np.take(x, i1, axis=axis) * w


def warp_constraint(c: Constraint | None, tm: TimeMap) -> Constraint | None:
    """Song-frame pins on the nearest reference frames (the first pin wins where two song frames meet)."""
    if c is None or not c.any:
        return None
    n_ref = tm.n_ref
    mask = np.zeros((n_ref, c.mask.shape[1]), dtype=bool)
    values = np.zeros((*c.values.shape[:-3], n_ref, *c.values.shape[-2:]))
    for j in np.nonzero(c.mask.any(axis=1))[0][::-1]:        # later frames first, so earlier ones win
        k = int(np.clip(np.round(tm.ref_frames[j]), 0, n_ref - 1))
        mask[k] = c.mask[j]
        values[..., k, :, :] = c.values[..., j, :, :]
    return Constraint(mask, values)


@dataclass
class TempoLock:
    """What a request needs to be generated tempo-locked: the map and the music heard at reference time."""

    time_map: TimeMap
    music: np.ndarray | None          # (La_ref, 80) log-Mel at reference time
    rhythm: np.ndarray | None         # (N_ref, R) rhythm channels at reference time
    ref_bpm: float

    def inner(self, r: SampleRequest) -> SampleRequest:
        """The request at reference time (pins and warm start warped; the feet are planted by the lock, at
        reference time and after the warp back)."""
        tm = self.time_map
        warm = None
        if r.warm_start is not None:
            warm = resample_frames(np.asarray(r.warm_start, np.float64), tm.song_frames_of_ref(), axis=-3)
        # a seam of song frames covers the reference frames its pins land on (warp_constraint: the nearest)
        seam = int(np.clip(np.round(tm.ref_frames[r.seam - 1]), 0, tm.n_ref - 1)) + 1 if r.seam else 0
        return dataclasses.replace(r, n_frames=tm.n_ref, music=self.music, rhythm=self.rhythm,
                                   constraint=warp_constraint(r.constraint, tm), warm_start=warm, plant_feet=None,
                                   tempo_lock=None, seam=seam)

    def back(self, positions: np.ndarray) -> np.ndarray:
        """``(B, N_ref, J, 3)`` at reference time -> ``(B, N, J, 3)`` on the song's clock."""
        return self.time_map.back(positions)

    def attention_back(self, capture, audio_fps: float):
        """An ``AttentionCapture`` of the reference-time pass with both axes on the song's clock (None stays None):
        see :func:`song_clock_attention`."""
        return None if capture is None else song_clock_attention(capture, self.time_map, audio_fps)


def song_clock_attention(capture, tm: TimeMap, audio_fps: float):
    """The maps of a pass at reference time, moved onto the song's clock: each query row is read at the
    reference frame its song frames were generated at, and each music key at the reference mel frame that heard
    that song time (linear between neighbours); each row's music mass is kept, so the null and text keys keep
    their share. A song frame then shows where the model listened on the song it hears."""
    import torch
    n_song = int(tm.ref_frames.shape[0])
    n_song_keys = int(np.ceil(n_song * audio_fps / tm.fps - 1e-9))     # the song's mel frames of the window
    start, end = capture.layout.get("music", (0, 0))
    maps = {}
    for level, m in capture.maps.items():
        stride = int(capture.stride[level])
        w = m.detach().to(torch.float64).cpu().numpy()                     # (B, H, Nq_ref, Lk)
        nq = -(-n_song // stride)
        # query rows: song row i covers song frames i*stride...; read the reference row at its first frame
        ref_rows = tm.ref_frames[np.minimum(np.arange(nq) * stride, n_song - 1)] / stride
        w = resample_frames(w, np.clip(ref_rows, 0, w.shape[2] - 1), axis=2)
        if end > start:
            w = np.concatenate([w[..., :start], _music_keys_on_song(w[..., start:end], tm, audio_fps, n_song_keys),
                                w[..., end:]], axis=-1)
        maps[level] = torch.as_tensor(w, dtype=torch.float32)
    layout = dict(capture.layout)
    if end > start:
        delta = n_song_keys - (end - start)                  # music keys gained or lost; later keys move with them
        layout = {k: ((a, b + delta) if k == "music" else (a + delta, b + delta) if a >= end else (a, b))
                  for k, (a, b) in capture.layout.items()}
    return dataclasses.replace(capture, maps=maps, layout=layout)


def _music_keys_on_song(w: np.ndarray, tm: TimeMap, audio_fps: float, n_song_keys: int) -> np.ndarray:
    """``(..., L_ref)`` weights on reference mel keys -> ``(..., L_song)`` on the song's mel frames of the window,
    each row's total kept."""
    n_ref_keys = w.shape[-1]
    ref_t = np.arange(tm.n_ref) / tm.fps
    tau = np.arange(n_ref_keys) / audio_fps                  # reference seconds of each key
    song_of_key = np.interp(tau, ref_t, tm.song_times)       # the song seconds each key heard
    beyond = tau > ref_t[-1]
    song_of_key[beyond] = tm.song_times[-1] + (tau[beyond] - ref_t[-1]) * tm.rates[-1]
    song_t = np.arange(n_song_keys) / audio_fps
    # the key (fractional) that heard each song mel frame: song_of_key is increasing (rates > 0)
    key_of_song = np.interp(song_t, song_of_key, np.arange(n_ref_keys, dtype=np.float64))
    out = resample_frames(w, key_of_song, axis=-1)
    total_ref = w.sum(axis=-1, keepdims=True)
    total_song = out.sum(axis=-1, keepdims=True)
    return out * np.where(total_song > 0, total_ref / np.maximum(total_song, 1e-300), 0.0)


def locked_stream(stream_fn, r: SampleRequest) -> Generator:
    """Run ``stream_fn(inner request)`` (the pipeline's stream: one window or many) at reference time and give
    its steps and result on the song's clock: previews and maps warped back, pins exact again, feet planted
    at reference time and last. A long request's :class:`~core.diffusion.long.LongProgress` comes back as a
    window of the song's frames (:meth:`TimeMap.window`)."""
    from core.features.audio import AUDIO_FPS
    from core.motion_repr import positions_to_features

    lock: TempoLock = r.tempo_lock
    inner = lock.inner(r)
    gen = stream_fn(inner)
    try:
        while True:
            try:
                report = next(gen)
            except StopIteration as stop:
                result: SampleResult = stop.value
                break
            if getattr(report, "start_frame", None) is None:
                # the maps are on the reference clock (queries reference frames, keys the warped song): both axes
                # go back through the time map
                yield dataclasses.replace(report, preview=lock.back(report.preview),
                                          attention=lock.attention_back(report.attention, AUDIO_FPS))
                continue
            # a window of a long request goes back through its own part of the map, and is reported as a window
            # of the song's frames: its preview and maps are then placed at its song start, as without the lock
            first, sub = lock.time_map.window(report.start_frame, report.n_frames)
            step = report.step
            att = None if step.attention is None else song_clock_attention(step.attention, sub, AUDIO_FPS)
            done = report.window_positions
            yield dataclasses.replace(
                report, start_frame=first, n_frames=int(sub.ref_frames.shape[0]),
                step=dataclasses.replace(step, preview=Deferred(functools.partial(_preview_back, step, sub)),
                                         attention=att),
                window_positions=None if done is None else sub.back(done))
    finally:
        gen.close()
    made = result.positions
    if r.plant_feet is not None:
        # where the dance was made first, at the pace the model danced it: played 1.3x as fast, a slow contact
        # glides past the cleanup's contact speed and was kept gliding (bench/reports/feet.md); again below, for
        # the frames the warp interpolates
        made = planted(made, r.plant_feet, inner.constraint)
    positions = lock.back(made)
    if r.constraint is not None and r.constraint.any:
        feats = positions_to_features(positions.astype(np.float64))
        known = r.constraint.features()
        feats = np.where(r.constraint.feature_mask(), known, feats)
        from core.motion_repr import features_to_positions
        positions = features_to_positions(feats).astype(np.float32)
    if r.character is not None:         # frames interpolated between reference frames: bones exact again
        positions = on_character(positions, r.character, r.constraint, r.seam)
    if r.plant_feet is not None:
        positions = planted(positions, r.plant_feet, r.constraint)
    return SampleResult(positions=positions, features=positions_to_features(positions.astype(np.float64)).astype(
        np.float32), n_steps=result.n_steps, seed=result.seed)


def _preview_back(step: SampleStep, tm: TimeMap) -> np.ndarray:
    return tm.back(step.preview)


def reference_music(mel: np.ndarray, start_s: float, tm: TimeMap, audio_fps: float, n_mel: int) -> np.ndarray:
    """``n_mel`` log-Mel frames at reference time: reference mel frame m hears song time
    ``start + s(m / audio_fps)`` (song mel frames interpolated, as tempo augmentation reads them)."""
    from core.features.audio import N_MELS, SILENCE_DB
    tau = np.arange(n_mel) / audio_fps
    ref_t = np.arange(tm.n_ref) / tm.fps
    # song seconds of each reference mel frame: the map between reference frames, extended at the end rate
    song_t = np.interp(tau, ref_t, tm.song_times)
    beyond = tau > ref_t[-1]
    song_t[beyond] = tm.song_times[-1] + (tau[beyond] - ref_t[-1]) * tm.rates[-1]
    pos = (start_s + song_t) * audio_fps
    out = np.full((n_mel, N_MELS), SILENCE_DB, dtype=np.float32)
    inside = pos <= mel.shape[0] - 1
    if inside.any():
        out[inside] = resample_frames(mel, pos[inside], axis=0)
    return out
