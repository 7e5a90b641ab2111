"""A live session: record an input, listen to it, generate the dance just behind it, keep it all.

Threads, and why none waits on another's slow work:

- the input's own thread (PortAudio's callback, or the file player) only queues each block;
- *ingest* takes the blocks off the queue: the input clock (:class:`~core.live.player.AudioClock`), the WAV's
  queue, and the 16 kHz audio the listener hears (``soxr`` streaming resampler);
- *generate* owns the model: whenever a hop of new sound has been heard it hears the past
  (:meth:`LiveListener.hear`), and asks :meth:`core.pipeline.Pipeline.request` for the window of the last
  ``window`` frames whose first frames (those generated before) are pinned: a forecast from seed frames, so
  the seam holds, tempo-locked to the live beats with the style prompt applied (the request's defaults);
- *keep* writes the WAV and a snapshot of the project every :data:`~core.live.keep.FLUSH_S` seconds;
- the view (the editor's timer, or :meth:`LiveSession.run_headless` for ``mofusion live``) asks the
  :class:`~core.live.player.LivePlayer` which frame to show.

Stopping (:meth:`LiveSession.stop`, or the input's ``seconds``) ends the recording; the dance is generated to
the last frame of what was heard and the project written (:meth:`LiveSession.finish`).
"""
from __future__ import annotations

import math
import queue
import shutil
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from core.features.audio import SR

from . import LIVE_FULL_PASS_EVERY, LIVE_STEPS
from .inputs import InputSource, LiveInputError
from .keep import FLUSH_S, CaptureWav, LiveKeepError, live_project
from .listen import LiveListener
from .player import GOAL_S, AudioClock, LivePlayer

FIRST_STALL_S = 6.0       # the first block may take this long (PulseAudio's first record buffer: ~1.5 s measured)
STALL_S = 2.0             # afterwards a silence of blocks this long means the input has gone
SILENCE_NOTE_S = 3.0


class LiveSessionError(ValueError):
    """A live session that cannot start or go on; the message names the problem."""


@dataclass
class LiveOptions:
    style: str = ""                   # the style prompt ("a waltz", or any text)
    seconds: float | None = None      # stop after this much input (None: until stop())
    steps: int = LIVE_STEPS           # sampler steps a window (DPM-Solver++: 4 judged as plausible as 6, 2/3 the time)
    full_pass_every: int = LIVE_FULL_PASS_EVERY   # RequestSettings.full_pass_every of each window
    hop_s: float = 0.2                # new sound heard before the next window (or the window's time, if longer)
    window: int = 64                  # frames a window holds (context pinned + new)
    first: int = 24                   # frames heard before the first window
    max_new: int = 45                 # most new frames in one window (a generator behind catches up by these)
    goal_s: float = GOAL_S
    seed: int = 0
    flush_s: float = FLUSH_S


@dataclass
class LiveResult:
    project: Path | None
    wav: Path | None
    stats: object
    notes: list[str] = field(default_factory=list)
    error: str | None = None


class LiveSession:
    def __init__(self, pipe, source: InputSource, out: str | Path, options: LiveOptions | None = None):
        from core.editing.settings import GenerationSettings
        self.pipe = pipe
        self.source = source
        self.options = o = options or LiveOptions()
        self.out = Path(out)
        if self.out.suffix != ".mofusion":
            raise LiveSessionError(f"{self.out}: a live session is kept as a .mofusion project; name one")
        self.wav_path = self.out.with_suffix(".wav")
        self.settings = GenerationSettings(text=o.style, length_s=float(o.seconds or 8.0)).replaced(
            steps=int(o.steps), seed=int(o.seed), full_pass_every=int(o.full_pass_every))
        self.clock = AudioClock()
        self.player = LivePlayer(self.clock, pipe.fps, o.goal_s)
        self.listener = LiveListener(pipe.style_of(o.style) if o.style else None)   # "a waltz" -> "waltz"
        self.notes: list[str] = []
        self.error: str | None = None
        self._q: queue.SimpleQueue = queue.SimpleQueue()
        self._raw = 0                        # input samples taken (device rate)
        self._limit = None if o.seconds is None else int(round(o.seconds * source.rate))
        self._recording = threading.Event()
        self._input_done = threading.Event()
        self._generated = threading.Event()
        self._wake = threading.Condition()
        self._wav_lock = threading.Lock()
        self._threads: list[threading.Thread] = []
        self._window_times: list[float] = []
        self.window_log: list[tuple[int, int, float, float]] = []   # (first new frame, end, began, done) a window
        self._wav: CaptureWav | None = None
        self._silent_since: float | None = 0.0
        self._resampler = None
        self.bpm = 0.0

    # --- starting -------------------------------------------------------------------------------
    def prepare(self) -> None:
        """Load what the first window needs (librosa's tempo, the model's caches) before recording starts,
        with one window on noise: the first real window then takes its usual time."""
        rng = np.random.default_rng(0)
        warm = LiveListener()
        warm.feed((rng.standard_normal(int(4 * SR)) * 0.1).astype(np.float32))
        hearing = warm.hear()
        cond = warm.condition(hearing)
        n = min(self.options.window, int(3.5 * self.pipe.fps))
        req = self.pipe.request(n, music=cond, music_start=0.0, text=self.options.style or None,
                                settings=self.settings.sampling)
        self.pipe.sample(req)

    def start(self, generate: bool = True) -> None:
        """Start recording and listening; with ``generate`` False the caller runs :meth:`generate` on its own thread
        (the window's engine thread, which owns the model) instead of the session's own generate thread."""
        if self.source.rate != SR:
            import soxr
            self._resampler = soxr.ResampleStream(self.source.rate, SR, 1, dtype="float32")
        self._wav = CaptureWav(self.wav_path, self.source.rate)      # LiveKeepError names an unwritable folder
        self._recording.set()
        threads = [("live-ingest", self._ingest), ("live-keep", self._keep)]
        if generate:
            threads.insert(1, ("live-generate", self._generate))
        for name, fn in threads:
            t = threading.Thread(target=self._guarded(fn), name=name, daemon=True)
            self._threads.append(t)
            t.start()
        self.source.start(self._on_block)

    def _on_block(self, block: np.ndarray, arrival: float) -> None:      # the input's thread: queue and return
        if self._recording.is_set():
            self._q.put((block, arrival))

    def _guarded(self, fn):
        def run():
            try:
                fn()
            except Exception as e:  # noqa: BLE001 - a thread's failure stops the session with its message
                self._fail(f"{type(e).__name__}: {e}" if not isinstance(e, (ValueError, OSError)) else str(e))
        return run

    def _fail(self, message: str) -> None:
        if self.error is None:
            self.error = message
        self.stop()

    # --- ingest ---------------------------------------------------------------------------------
    def _ingest(self) -> None:
        try:
            self._take_blocks()
        finally:
            self._hear(np.zeros(0, np.float32), last=True)
            self._input_done.set()
            with self._wake:
                self._wake.notify_all()

    def _take_blocks(self) -> None:
        last = time.perf_counter()
        got_any = False
        while True:
            try:
                block, arrival = self._q.get(timeout=0.1)
            except queue.Empty:
                if not self._recording.is_set():
                    break
                self._check_input(time.perf_counter() - last, got_any)
                continue
            got_any = True
            last = time.perf_counter()
            if self._limit is not None:
                block = block[:max(0, self._limit - self._raw)]
            if block.size:
                self.clock.block(self._raw / self.source.rate, arrival)
                with self._wav_lock:
                    self._wav.add(block)
                self._raw += block.size
                self._hear(block, last=False)
            if self._limit is not None and self._raw >= self._limit:
                self.stop()

    def _check_input(self, quiet: float, got_any: bool) -> None:
        at = f"after {self._raw / self.source.rate:.1f} s"
        if getattr(self.source, "ended", False):
            self.notes.append(f"{self.source.failure} {at}: the session stopped there")
            self.stop()
        elif self.source.failure:
            raise LiveInputError(f"{self.source.failure} {at}")
        elif quiet > (STALL_S if got_any else FIRST_STALL_S):
            raise LiveInputError(
                f"the input {self.source.name!r} stopped delivering sound {at} (unplugged, or its device went "
                "away)" if got_any else f"the input {self.source.name!r} delivers no sound at all (no block in "
                f"{quiet:.0f} s)")

    def _hear(self, block: np.ndarray, last: bool) -> None:
        y = block if self._resampler is None else self._resampler.resample_chunk(block, last=last)
        if y.size:
            self.listener.feed(y)
            self._note_silence(y)
        with self._wake:
            self._wake.notify_all()

    def _note_silence(self, y: np.ndarray) -> None:
        from core.features.audio import SILENCE_PEAK
        t = self.listener.heard_s
        if float(np.max(np.abs(y))) >= SILENCE_PEAK:
            self._silent_since = None
        elif self._silent_since is None:
            self._silent_since = t
        elif t - self._silent_since >= SILENCE_NOTE_S and not any(n.startswith("silence") for n in self.notes):
            self.notes.append(f"silence on the input {self.source.name!r} from {self._silent_since:.1f} s: is "
                              "anything playing into it? (the dance goes on without a beat)")

    @property
    def silent(self) -> bool:
        return self._silent_since is not None and self.listener.heard_s - self._silent_since >= SILENCE_NOTE_S

    # --- generating -----------------------------------------------------------------------------
    def generate(self) -> None:
        """The dance, window by window, until the recording has ended and every frame heard is made (a session
        started with ``generate=False``); a failure stops the session with its message, as on its own thread."""
        self._guarded(self._generate)()

    def _generate(self) -> None:
        try:
            self._windows()
        finally:
            self._generated.set()

    def _windows(self) -> None:
        from core.constraints import Constraint
        o, fps = self.options, self.pipe.fps
        hop = max(1, int(round(o.hop_s * fps)))
        done, w = 0, 0
        rs = self.settings.sampling
        while True:
            final = self._input_done.is_set()
            heard = self.listener.heard_s
            total = int(math.floor(self._raw / self.source.rate * fps + 1e-6)) if final else None
            target = total if final else int(math.floor(heard * fps))
            new = target - done
            if new <= 0 and final:
                break
            if new < (o.first if done == 0 else hop) and not (final and new > 0):
                with self._wake:
                    self._wake.wait(0.05)
                continue
            end = done + min(new, o.max_new)
            hearing = self.listener.hear()
            self.bpm = hearing.bpm
            start = max(0, end - o.window, int(math.ceil(hearing.start * fps - 1e-9)))
            cond = self.listener.condition(hearing)
            # one frame more than is kept: a tempo-locked window's last frame can be its reference dance's last
            # frame held (the warp back clips at the end), and the next window starts with a fresh one
            n = end - start + 1
            constraint, seam = None, 0
            if done > start:
                past = self.player.motion()[start:done]
                padded = np.concatenate([past, np.repeat(past[-1:], n - past.shape[0], axis=0)])
                constraint, seam = Constraint.seed_frames(padded, past.shape[0]), past.shape[0]   # what was shown
            t0 = time.perf_counter()
            req = self.pipe.request(n, music=cond, music_start=max(0.0, start / fps - hearing.start),
                                    text=o.style or None, settings=rs, constraint=constraint, seam=seam,
                                    seed=(int(o.seed) + w) % (2 ** 31))
            res = self.pipe.sample(req)
            t1 = time.perf_counter()
            self._window_times.append(t1 - t0)
            self.window_log.append((done, end, t0, t1))
            self.player.add(res.positions[0][done - start:end - start])
            done, w = end, w + 1

    # --- keeping --------------------------------------------------------------------------------
    def _keep(self) -> None:
        next_flush = time.perf_counter() + self.options.flush_s
        while not self._input_done.wait(0.2):
            if time.perf_counter() >= next_flush:
                next_flush += self.options.flush_s
                self._snapshot()

    def _snapshot(self) -> None:
        from core.project import save_project
        with self._wav_lock:
            self._wav.flush()              # LiveKeepError: the disk is full; the unwritten samples stay queued
        motion = self.player.motion()
        if motion.shape[0]:
            try:
                save_project(self._project(motion, final=False), self.out, backup=False)
            except OSError as e:
                raise LiveKeepError(e.errno, f"the project {self.out} could not be written: {e}") from None

    def _project(self, motion, final: bool):
        stats = self.player.stats()
        info = {"input": self.source.name, "rate": self.source.rate, "seconds": self._raw / self.source.rate,
                "tempo_track": [[round(t, 3), round(b, 2)] for t, b in self.listener.tempo_track[-2000:]],
                "latency_p50_s": stats.percentile(50) if stats.latencies else None,
                "latency_p95_s": stats.percentile(95) if stats.latencies else None,
                "overruns": stats.overruns, "steps": self.options.steps, "window": self.options.window,
                "hop_s": self.options.hop_s, "complete": final}
        return live_project(motion, self.pipe, self.wav_path, self._raw / self.source.rate, self.options.style,
                            self.settings, info, final)

    # --- stopping -------------------------------------------------------------------------------
    def stop(self) -> None:
        """End the recording (any thread); the dance is then generated to the end of what was heard."""
        if self._recording.is_set():
            self._recording.clear()
            self.source.stop()

    @property
    def recording(self) -> bool:
        return self._recording.is_set()

    @property
    def heard_s(self) -> float:
        return self._raw / self.source.rate

    @property
    def generated(self) -> bool:
        """The dance has been generated to the end of the recording (the recording has ended)."""
        return self._generated.is_set()

    def window_times(self) -> list[float]:
        return list(self._window_times)

    def finish(self, timeout: float = 120.0) -> LiveResult:
        """Wait for the dance to reach the end of the recording and keep the session; what could not be written
        where asked is written to a folder of its own, and the result says where."""
        self.stop()
        for t in self._threads:
            t.join(timeout)
        stats = self.player.stats()
        motion = self.player.motion()
        if motion.shape[0] == 0:
            self._close_wav()
            return LiveResult(None, self.wav_path if self._wav and self._wav.written else None, stats,
                              self.notes, self.error or "the session heard too little sound to make a dance")
        try:
            self._write_final(motion)
            return LiveResult(self.out, self.wav_path, stats, self.notes, self.error)
        except (LiveKeepError, OSError, ValueError) as e:
            first = str(e)
        where = self._write_elsewhere(motion)
        err = f"{first}; everything captured was written to {where} instead" if where else \
            f"{first}; nowhere else could be written either: the capture is still in memory"
        if self.error:
            err = f"{self.error}; {err}"
        return LiveResult(where / self.out.name if where else None, where / self.wav_path.name if where else None,
                          stats, self.notes, err)

    def _write_final(self, motion) -> None:
        from core.project import save_project
        with self._wav_lock:
            self._wav.flush()
        self._close_wav()
        save_project(self._project(motion, final=True), self.out, backup=False)

    def _close_wav(self) -> None:
        if self._wav is not None:
            self._wav.close()

    def _write_elsewhere(self, motion) -> Path | None:
        """The whole capture (what reached the disk and what did not) and the project in a temporary folder."""
        from core.project import save_project
        try:
            folder = Path(tempfile.mkdtemp(prefix="mofusion-live-"))
            wav = folder / self.wav_path.name
            if self._wav is not None:
                self._wav.close()
                shutil.copyfile(self.wav_path, wav) if self.wav_path.exists() else None
                moved = CaptureWav.__new__(CaptureWav)
                moved.path, moved.rate, moved.written = wav, self._wav.rate, self._wav.written
                moved._pending = list(self._wav._pending)
                moved._f = open(wav, "r+b") if wav.exists() else open(wav, "w+b")
                moved.flush()
                moved.close()
            old_out, old_wav = self.out, self.wav_path
            self.out, self.wav_path = folder / old_out.name, wav
            try:
                save_project(self._project(motion, final=True), self.out, backup=False)
            finally:
                self.out, self.wav_path = old_out, old_wav
            return folder
        except (OSError, ValueError):
            return None

    def run_headless(self, tick_s: float = 1 / 60) -> LiveResult:
        """``mofusion live``: drive the player as a view would (every ``tick_s``) until the recording ends and
        every frame made has been shown, then keep the session."""
        while self.recording or not self.generated:
            self.player.frame_at()
            time.sleep(tick_s)
        deadline = time.perf_counter() + 10.0
        while self.player.shown < self.player.n_frames - 1 and time.perf_counter() < deadline:
            self.player.frame_at()
            time.sleep(tick_s)
        return self.finish()
