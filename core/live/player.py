"""Playing the live dance on the input's audio clock, and measuring it.

Frame ``k`` of the dance is the move to the sound at ``k / fps`` seconds of input; that sound reached the input
at ``arrival(k)`` (the input's clock, :class:`AudioClock`). The view shows, at wall time ``now``, the frame of
input time ``now - T0 - delay``: the dance runs ``delay`` behind the sound, steadily, so each move keeps its
place against the music. ``delay`` starts at the goal (:data:`GOAL_S`) or at what the generator needs (the
recent windows' readiness, :meth:`LivePlayer.need`); when a frame is due before it is ready (an *overrun*) the
view waits on it (the delay grows by the wait) instead of skipping it, and when the generator has room again
the view plays :data:`CATCH_UP` times as fast until the delay is back, so no frame is skipped and none shown
twice. The view joins the dance at the first frame it can show on time. The latency of a frame is when it was
shown less when its sound reached the input.
"""
from __future__ import annotations

import collections
import math
import threading
import time
from dataclasses import dataclass

import numpy as np

# the delay aimed at; the view runs at the larger of this and what the generator needs (:meth:`LivePlayer.need`).
# At 0.5 s it was a floor under every latency (p95 0.5 s + a tick at best); at 0.3 s the delay is what the
# generator needs: a hop (0.2 s), a window's compute and the margin
GOAL_S = 0.3
MARGIN_S = 0.05
CATCH_UP = 1.05            # the view's speed while it takes back delay it no longer needs


class AudioClock:
    """Input seconds against ``time.perf_counter()``: ``T0`` is the wall time of input time 0, taken as the
    earliest of the blocks' own estimates over the last minute (a late callback is jitter, never the clock)."""

    def __init__(self):
        self._lock = threading.Lock()
        self._t0s: collections.deque = collections.deque()
        self.t0: float | None = None

    def block(self, start_s: float, arrival: float) -> None:
        """A block whose first sample is at input time ``start_s`` reached the input at wall time ``arrival``."""
        est = arrival - start_s
        with self._lock:
            while self._t0s and self._t0s[0][1] < est - 60.0:
                self._t0s.popleft()
            while self._t0s and self._t0s[-1][1] >= est:
                self._t0s.pop()
            self._t0s.append((start_s, est))
            self.t0 = self._t0s[0][1]

    def arrival(self, input_s: float) -> float:
        return (self.t0 or 0.0) + input_s


@dataclass
class LiveStats:
    latencies: list          # seconds, one per frame shown
    overruns: int
    frames: int              # frames of dance made
    shown: int               # frames shown live
    first_shown: int | None  # the frame the view joined at
    display_skipped: int     # frames a late redraw passed over (each still in the dance)

    def percentile(self, q: float) -> float:
        return float(np.percentile(self.latencies, q)) if self.latencies else math.nan

    def line(self) -> str:
        """The session's last line: ``latency p50 <ms> ms, p95 <ms> ms; overruns <n>; frames <n>``."""
        p50, p95 = self.percentile(50), self.percentile(95)

        def ms(v: float) -> str:
            return "nan" if math.isnan(v) else f"{v * 1000:.0f}"
        return f"latency p50 {ms(p50)} ms, p95 {ms(p95)} ms; overruns {self.overruns}; frames {self.frames}"


class LivePlayer:
    """The live view's clock: :meth:`add` frames as they are made (any thread), :meth:`frame_at` from the view."""

    def __init__(self, clock: AudioClock, fps: float, goal_s: float = GOAL_S):
        self.clock = clock
        self.fps = float(fps)
        self.goal = float(goal_s)
        self._lock = threading.Lock()
        self._frames: list[np.ndarray] = []
        self._need: collections.deque = collections.deque(maxlen=20)   # readiness of recent windows' first frames
        self.delay = float(goal_s)
        self._shown = -1
        self._stalled = False
        self._last = None
        self.latencies: list[float] = []
        self.overruns = 0
        self.first_shown: int | None = None
        self.display_skipped = 0

    @property
    def n_frames(self) -> int:
        return len(self._frames)

    def add(self, frames: np.ndarray, ready: float | None = None) -> None:
        """Append ``(n, J, 3)`` frames, ready at wall time ``ready`` (now)."""
        ready = time.perf_counter() if ready is None else ready
        with self._lock:
            first = len(self._frames)
            self._frames.extend(np.asarray(frames, np.float32))
            if self.clock.t0 is not None:
                self._need.append(ready - self.clock.arrival(first / self.fps))

    def motion(self) -> np.ndarray:
        with self._lock:
            return np.stack(self._frames) if self._frames else np.zeros((0, 0, 3), np.float32)

    def need(self) -> float:
        """The delay the generator has needed lately: the 90th percentile of how late after its sound each
        recent window's first frame was ready, plus a margin."""
        if not self._need:
            return self.goal
        return float(np.percentile(np.asarray(self._need), 90)) + MARGIN_S

    def frame_at(self, now: float | None = None) -> tuple[int, np.ndarray] | None:
        """(frame index, pose) to show at wall time ``now``; None before the dance can start."""
        now = time.perf_counter() if now is None else now
        with self._lock:
            n = len(self._frames)
            if n == 0 or self.clock.t0 is None:
                return None
            want = max(self.goal, self.need())
            if self._last is not None:
                dt = now - self._last
                if self.delay > want and self._shown < n - 1 - int(self.fps * MARGIN_S):
                    self.delay = max(want, self.delay - dt * (CATCH_UP - 1.0))     # take back unneeded delay
                elif self.delay < want and self._shown < n - 1:
                    self.delay = min(want, self.delay + dt * (CATCH_UP - 1.0))     # give the generator room
            self._last = now
            k = int(math.floor((now - self.clock.t0 - self.delay) * self.fps))
            if self.first_shown is None:
                if k < 0:
                    return None
                k = min(k, n - 1)          # the view joins at the first frame it can show on time
                self.first_shown = k
                self._shown = k - 1
            if k > n - 1:                  # due before it is made: wait for it, the delay grows by the wait
                if not self._stalled:
                    self.overruns += 1
                    self._stalled = True
                k = n - 1
                self.delay = now - self.clock.t0 - (k + 0.999) / self.fps
            else:
                self._stalled = False
            k = max(k, self._shown)
            for j in range(self._shown + 1, k + 1):
                self.latencies.append(now - self.clock.arrival(j / self.fps))
            if k - self._shown > 1:
                self.display_skipped += k - self._shown - 1
            self._shown = k
            return k, self._frames[k]

    @property
    def shown(self) -> int:
        return self._shown

    def stats(self) -> LiveStats:
        with self._lock:
            shown = 0 if self.first_shown is None else self._shown - self.first_shown + 1
            return LiveStats(list(self.latencies), self.overruns, len(self._frames), shown, self.first_shown,
                             self.display_skipped)
