"""The engine: it lives on the worker thread, owns the ``Pipeline`` and torch, and never touches a widget.

Jobs arrive as queued signals and run one after another; a sampling job older than the newest (the
:class:`Tickets`) is skipped or stopped between two steps. What goes back is a plain numpy copy: previews
``(B, N, J, 3)`` at most :data:`PREVIEW_HZ` a second (the result always arrives), results, attention maps.
"""
from __future__ import annotations

import itertools
import logging
import math
import threading
import time

import numpy as np
from PySide6.QtCore import QObject, Signal, Slot

from core.editing.model import CheckpointInfo

from .jobs import GenerationResult, SampleJob

log = logging.getLogger(__name__)

PREVIEW_HZ = 20.0
MAX_ATTENTION_STEPS = 24      # attention of longer runs is kept for evenly spaced steps (memory)


class Tickets:
    """The newest sampling job id, shared by both threads: a job older than it is superseded."""

    def __init__(self):
        self._lock = threading.Lock()
        self._latest = 0
        self._ids = itertools.count(1)

    def new(self, sampling: bool) -> int:
        with self._lock:
            i = next(self._ids)
            if sampling:
                self._latest = i
            return i

    def supersede_all(self) -> None:
        with self._lock:
            self._latest = next(self._ids)

    @property
    def latest(self) -> int:
        with self._lock:
            return self._latest

    def stale(self, job_id: int) -> bool:
        with self._lock:
            return job_id != self._latest

def _attention_maps(capture) -> tuple[dict | None, dict]:
    """``AttentionCapture`` -> ({level: (H, Nq, La) of batch item 0, music keys}, strides).

    The maps are kept as float16: they are only drawn and scored (weights in [0, 1], to three significant
    digits), and a whole dance's heatmap held 157 MB of float32 maps after a 3-minute song and 20 edits."""
    if capture is None:
        return None, {}
    start, end = capture.layout.get("music", (0, 0))
    if end <= start:
        return None, {}
    maps = {}
    for level, m in capture.maps.items():
        maps[level] = np.array(m[0, :, :, start:end].detach().cpu().numpy(), dtype=np.float16, copy=True)
    return maps, {k: int(v) for k, v in capture.stride.items() if k in maps}


class Engine(QObject):
    """Runs on the worker thread; never touches a widget."""

    checkpoint_loaded = Signal(int, object)
    audio_loaded = Signal(int, object)
    audio_stage = Signal(int, str)                  # job id, the stage a song's loading is at (core.editing.song)
    started = Signal(int, int)                      # job id, total steps
    preview = Signal(int, object, int, int)         # job id, (B, N, J, 3), step index, total
    progress = Signal(int, int, int, float)         # job id, step index, total, ms per step
    finished = Signal(int, object)                  # job id, GenerationResult
    cancelled = Signal(int)
    failed = Signal(int, str)

    def __init__(self, tickets: Tickets, threads: int | None, device: str):
        super().__init__()
        self._tickets = tickets
        self._threads = threads      # None: core.device's load-aware default, resolved on this thread
        self._device = device
        self._pipeline = None
        self._configured = False

    def _configure(self) -> None:
        # torch's pools are set once, here, by the only thread that ever runs torch
        if not self._configured:
            from core.device import configure_threads
            configure_threads(self._threads)
            self._configured = True

    @Slot(int, str, object)
    def run(self, job_id: int, kind: str, payload) -> None:
        try:
            self._configure()
            if kind == "checkpoint":
                self._load_checkpoint(job_id, payload)
            elif kind == "audio":
                self._load_audio(job_id, payload)
            elif kind == "sample":
                self._sample(job_id, payload)
            elif kind == "live":
                self._live(payload)
            else:
                raise ValueError(f"unknown job kind {kind!r}")
        except Exception as e:  # the worker must survive anything a job does; the GUI is told
            log.exception("worker job %d (%s) failed", job_id, kind)
            self.failed.emit(job_id, _describe(e))
        finally:
            _give_back_memory()

    def _load_checkpoint(self, job_id: int, path) -> None:
        from core.pipeline import Pipeline
        pipe = Pipeline.from_checkpoint(path, device=self._device, threads=self._threads)
        self._pipeline = pipe
        info = CheckpointInfo(path=pipe.path, skeleton=pipe.skeleton, fps=pipe.fps, card=pipe.card,
                              window=pipe.window, has_music=pipe.has_music, has_text=pipe.has_text,
                              config=pipe.checkpoint_config)
        self.checkpoint_loaded.emit(job_id, info)

    def _live(self, run) -> None:
        """A live take on this thread and this Pipeline (the editor's: one model in memory, one thread running
        torch): ``run(pipeline)`` opens the session and generates its dance until the recording ends; the jobs
        queued meanwhile run after it."""
        if self._pipeline is None:
            raise RuntimeError("no model is loaded yet")
        run(self._pipeline)

    def _load_audio(self, job_id: int, path) -> None:
        from core.editing.model import AudioData
        from core.features.audio import AudioError, load_audio
        from core.limits import check_regular_file
        from core.pipeline import Pipeline
        check_regular_file(path, str(path), AudioError)      # a FIFO or a device would block the decoder
        from .song_analysis import song_beats
        self.audio_stage.emit(job_id, "decode")
        clip = load_audio(path)
        # a silent song loads: it has no beat, and a tempo-locked dance to it follows its style's tempo
        # the CLI's music condition (the song's tempo map where it has one), so both show the same beats;
        # it needs no weights, so a song opened before the model is conditioned the same way
        music = Pipeline.music_condition(self._pipeline, clip)
        del clip
        self.audio_stage.emit(job_id, "beats")
        # in a child interpreter, at every style's level: a prompt naming a style later re-levels them at no cost
        found = song_beats(music, lambda: self.audio_stage.emit(job_id, "rhythm"))
        # playback gets its own decode at a listening rate; conditioning keeps the model's 16 kHz
        self.audio_stage.emit(job_id, "playback")
        play = load_audio(path, sr=44100)
        self.audio_loaded.emit(job_id, AudioData(path=str(path), samples=play.samples, sr=play.sr,
                                                 beats=found.beats, music=music, levels=found.levels))

    def _sample(self, job_id: int, job: SampleJob) -> None:
        if self._tickets.stale(job_id):
            self.cancelled.emit(job_id)      # superseded while it waited in the queue: no torch work at all
            return
        if self._pipeline is None:
            raise RuntimeError("no model is loaded: open a checkpoint first (File > Open checkpoint)")
        from core.diffusion.long import LongProgress
        pipe = self._pipeline
        text = job.text or None

        def request(n_frames: int, music_start: float, constraint=None, warm=None):
            # the job's settings as they are (tempo lock where the model cannot: Pipeline.request leaves it off)
            return pipe.request(int(n_frames), job.music, float(music_start), text, settings=job.settings,
                                constraint=constraint, warm_start=warm, capture_attention=bool(job.capture_attention))

        if job.edit is not None:
            from core.diffusion.local_edit import edit_stream
            gen = edit_stream(pipe.stream, request, job.base, job.edit.windows, job.constraint,
                              warm_start=job.warm_start, fps=pipe.fps)
            total = len(job.edit.windows) * int(job.settings.steps)
            canvas = np.array(job.base[None], dtype=np.float32, copy=True)
        else:
            first = request(job.n_frames, 0.0, job.constraint, job.base if job.warm_start else None)
            gen = pipe.stream(first)
            total = int(first.settings.steps)
            canvas = None            # long requests: the whole sequence so far, windows stitched in
        interval = 1.0 / PREVIEW_HZ
        last_emit = -math.inf
        steps_ms: list[float] = []
        attention = _AttentionRecorder(job.capture_attention, job.n_frames)
        t_prev = time.perf_counter()
        self.started.emit(job_id, total)
        done_steps = 0
        try:
            while True:
                if self._tickets.stale(job_id):
                    self.cancelled.emit(job_id)
                    return
                try:
                    report = next(gen)
                except StopIteration as stop:
                    result = stop.value
                    break
                now = time.perf_counter()
                steps_ms.append((now - t_prev) * 1000.0)
                t_prev = now
                if isinstance(report, LongProgress):
                    step, start = report.step, int(report.start_frame)
                    if canvas is None:
                        canvas = np.repeat(step.preview[:, :1], job.n_frames, axis=1)
                    if canvas.shape[0] != step.preview.shape[0]:
                        canvas = np.repeat(canvas[:1], step.preview.shape[0], axis=0)
                    win = report.window_positions if report.window_positions is not None else step.preview
                    canvas[:, start:start + win.shape[1]] = win
                    if job.edit is None:
                        canvas[:, start + win.shape[1]:] = win[:, -1:]   # later frames hold the window's last pose
                    preview = canvas
                else:
                    step, start, preview = report, 0, report.preview
                index = done_steps
                done_steps += 1
                total = max(total, done_steps)
                self.progress.emit(job_id, index, total, steps_ms[-1])
                last = step.index == step.total - 1
                if last or now - last_emit >= interval:
                    last_emit = now
                    self.preview.emit(job_id, np.array(preview, dtype=np.float32, copy=True), index, total)
                attention.record(step, start, start / pipe.fps)
        finally:
            gen.close()
        from core.rig import on_rig
        # what the viewport shows is what a BVH plays back: the rig closest to the generated motion
        rig = on_rig(result.positions, pipe.skeleton, job.rig_offsets, getattr(result, "regions", None))
        self.finished.emit(job_id, GenerationResult(
            job_id=job_id, job=job, positions=rig.positions, n_steps=int(result.n_steps), seed=int(result.seed),
            ms_per_step=float(np.mean(steps_ms)) if steps_ms else 0.0, attention=attention.result(),
            rig_offsets=rig.offsets, regions=getattr(result, "regions", None),
            inbetween_by=getattr(result, "inbetween_by", ""),
            fit={"generated_bone_std_m": rig.generated_bone_std_m, "rig_error_mean_m": rig.error_mean_m,
                 "rig_error_max_m": rig.error_max_m}))


class _AttentionRecorder:
    """Keeps the attention of a run, window by window, for the whole-dance heatmap; memory bounded."""

    BUDGET = 24 * 2**20            # bytes of maps kept per run (float16: as many steps as 48 MB of float32)

    def __init__(self, on: bool, n_frames: int):
        self.on = on
        self.n_frames = int(n_frames)
        self.windows: dict[int, dict] = {}
        self.strides: dict = {}
        self.bytes = 0

    def record(self, step, start_frame: int, music_start: float) -> None:
        if not self.on or step.attention is None:
            return
        keep_every = max(1, math.ceil(step.total / MAX_ATTENTION_STEPS))
        if not (step.index % keep_every == 0 or step.index == step.total - 1):
            return
        maps, strides = _attention_maps(step.attention)
        if maps is None:
            return
        self.strides = strides
        w = self.windows.setdefault(start_frame, {"start_frame": int(start_frame), "music_start": float(music_start),
                                                  "n_frames": int(step.preview.shape[1]), "maps": [], "labels": []})
        size = sum(m.nbytes for m in maps.values())
        last = step.index == step.total - 1
        if not last and self.bytes + size > self.BUDGET:
            return                  # over budget: keep each window's final step only
        if last and w["maps"] and w["labels"][-1] == int(step.t):
            return
        w["maps"].append(maps)
        w["labels"].append(int(step.t))
        self.bytes += size

    def result(self) -> dict | None:
        windows = [w for _, w in sorted(self.windows.items()) if w["maps"]]
        if not windows:
            return None
        return {"windows": windows, "strides": self.strides, "n_frames": self.n_frames}


def _give_back_memory() -> None:
    """Hand the heap a finished job freed back to the system (glibc keeps freed arenas otherwise: a whole-song
    generation's hundreds of megabytes of temporaries would stay in the app's RSS for good)."""
    global _MALLOC_TRIM
    if _MALLOC_TRIM is None:
        import ctypes
        import ctypes.util
        try:
            _MALLOC_TRIM = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").malloc_trim
        except (OSError, AttributeError):
            _MALLOC_TRIM = False            # not glibc: nothing to do
    if _MALLOC_TRIM:
        _MALLOC_TRIM(0)


_MALLOC_TRIM = None


def _describe(e: BaseException) -> str:
    text = str(e).strip() or type(e).__name__
    return text if isinstance(e, (ValueError, RuntimeError, OSError)) else f"{type(e).__name__}: {text}"
