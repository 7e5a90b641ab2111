"""Playback with the music as the master clock.

With an audio device, the position is the sample being *heard*: the frames handed to the sound card, counted
inside the PortAudio callback (``sounddevice.OutputStream``), less those still queued before the speaker
(the callback's ``outputBufferDacTime`` on the stream's clock, else the stream's reported output latency).
The skeleton follows the music as it is heard, whatever the render rate and the device's buffering.
Without one (no PortAudio, no default output device, a stream that fails to open) playback runs silently on
a monotonic wall clock and :attr:`Playback.silent_reason` says why.

Speed other than 1x plays silently on the wall clock at that speed (no time-stretching: a stretched song
would not be the song the choreographer hears at 1x, and a resampled one changes its pitch). The status
bar is told.

A ``QTimer`` at about 60 Hz reads the clock and emits :attr:`Playback.position_changed` (seconds), which the
main window turns into the project's current frame. Loops wrap inside the callback (sample-exact).
"""
from __future__ import annotations

import logging
import threading
import time

import numpy as np
from PySide6.QtCore import QObject, QTimer, Signal

log = logging.getLogger(__name__)

TICK_MS = 16           # ~60 Hz


class _AudioClock:
    """A sounddevice output stream playing ``samples`` from a frame position it owns."""

    def __init__(self, samples: np.ndarray, sr: int, end_frames: int):
        import sounddevice as sd

        self._sd = sd
        self._samples = samples
        self._sr = int(sr)
        self._end = int(end_frames)
        self._lock = threading.Lock()
        self._frame = 0
        self._loop: tuple[int, int] | None = None
        self._heard_end: float | None = None     # stream time at which the last frame written is heard
        self._fresh = True                       # nothing written since start or seek: the position is exact
        sd.query_devices(kind="output")          # raises when there is no default output device
        self._stream = sd.OutputStream(samplerate=self._sr, channels=1, dtype="float32",
                                       callback=self._callback)

    def _callback(self, outdata, frames, time_info, status) -> None:  # PortAudio's thread
        out = outdata[:, 0]
        with self._lock:
            pos, loop = self._frame, self._loop
            written = 0
            while written < frames:
                stop = loop[1] if loop is not None else self._end
                if pos >= stop:
                    if loop is None:
                        out[written:] = 0.0
                        pos += frames - written
                        break
                    pos = loop[0]
                k = min(stop - pos, frames - written)
                chunk = self._samples[pos:pos + k]
                out[written:written + len(chunk)] = chunk
                out[written + len(chunk):written + k] = 0.0        # past the song's end: silence
                pos += k
                written += k
            self._frame = pos
            dac = float(getattr(time_info, "outputBufferDacTime", 0.0) or 0.0) if time_info is not None else 0.0
            self._heard_end = dac + frames / self._sr if dac > 0 else None
            self._fresh = False

    def start(self) -> None:
        self._stream.start()

    def stop(self) -> None:
        self._stream.stop()

    def close(self) -> None:
        try:
            self._stream.close()
        except Exception:  # a device that vanished mid-session must not stop the app closing
            log.exception("closing the audio stream failed")

    def position(self) -> float:
        """Seconds of the song being heard now (written frames less what is still queued)."""
        with self._lock:
            frame, heard_end, fresh = self._frame, self._heard_end, self._fresh
        written = frame / self._sr
        if fresh:
            return written
        if heard_end is not None:
            try:
                queued = heard_end - float(self._stream.time)
            except Exception:  # a stream without a clock (closed, or a stand-in): the device's own estimate
                queued = self.latency()
        else:
            queued = self.latency()
        return max(0.0, written - min(max(queued, 0.0), 1.0))

    def latency(self) -> float:
        """The output latency the stream reports (seconds; 0 where it reports none)."""
        lat = getattr(self._stream, "latency", 0.0)
        try:
            return float(lat if not isinstance(lat, (tuple, list)) else lat[-1])
        except (TypeError, ValueError):
            return 0.0

    def seek(self, seconds: float) -> None:
        with self._lock:
            self._frame = max(0, int(round(seconds * self._sr)))
            self._fresh = True

    def set_loop(self, loop: tuple[float, float] | None) -> None:
        with self._lock:
            self._loop = None if loop is None else (int(round(loop[0] * self._sr)), int(round(loop[1] * self._sr)))

    def set_end(self, seconds: float) -> None:
        with self._lock:
            self._end = int(round(seconds * self._sr))


class _WallClock:
    """Silent playback: position = start + (monotonic now - t0) * speed."""

    def __init__(self):
        self._pos = 0.0
        self._t0: float | None = None
        self.speed = 1.0
        self._loop: tuple[float, float] | None = None

    def start(self) -> None:
        if self._t0 is None:
            self._t0 = time.monotonic()

    def stop(self) -> None:
        self._pos = self.position()
        self._t0 = None

    def close(self) -> None:
        self.stop()

    def position(self) -> float:
        p = self._pos if self._t0 is None else self._pos + (time.monotonic() - self._t0) * self.speed
        if self._loop is not None and p >= self._loop[1]:
            a, b = self._loop
            p = a + (p - a) % (b - a)
            if self._t0 is not None:
                self._pos, self._t0 = p, time.monotonic()
        return p

    def seek(self, seconds: float) -> None:
        self._pos = max(0.0, float(seconds))
        if self._t0 is not None:
            self._t0 = time.monotonic()

    def set_loop(self, loop: tuple[float, float] | None) -> None:
        self._loop = loop

    def set_end(self, seconds: float) -> None:
        return None


class Playback(QObject):
    """Play/pause/seek/loop/speed over ``duration`` seconds, with the song when a device is there."""

    position_changed = Signal(float)
    playing_changed = Signal(bool)
    notice = Signal(str)               # why playback is silent, when it is

    def __init__(self, parent: QObject | None = None):
        super().__init__(parent)
        self._samples: np.ndarray | None = None
        self.path: str | None = None
        self._sr = 44100
        self._duration = 0.0
        self._loop: tuple[float, float] | None = None
        self._speed = 1.0
        self._clock: _AudioClock | _WallClock | None = None
        self._position = 0.0
        self._playing = False
        self.silent_reason: str | None = None
        self._timer = QTimer(self)
        self._timer.setInterval(TICK_MS)
        self._timer.timeout.connect(self._tick)

    # --- state -------------------------------------------------------------------------------------
    @property
    def playing(self) -> bool:
        return self._playing

    @property
    def position(self) -> float:
        return self._clock.position() if (self._playing and self._clock is not None) else self._position

    @property
    def duration(self) -> float:
        return self._duration

    @property
    def speed(self) -> float:
        return self._speed

    @property
    def loop(self) -> tuple[float, float] | None:
        return self._loop

    @property
    def audible(self) -> bool:
        return isinstance(self._clock, _AudioClock)

    # --- configuration -------------------------------------------------------------------------------
    def set_audio(self, samples: np.ndarray | None, sr: int | None = None, path: str | None = None) -> None:
        """The song to play: its decoded samples are held here, so playback goes on if the file is moved or
        deleted while the app plays it (``path`` is kept only to say which song it is)."""
        self.path = path
        was = self._playing
        self.pause()
        self._close_clock()
        self._samples = None if samples is None else np.ascontiguousarray(samples, dtype=np.float32)
        if sr is not None:
            self._sr = int(sr)
        if was:
            self.play()

    def set_duration(self, seconds: float) -> None:
        self._duration = max(0.0, float(seconds))
        if isinstance(self._clock, _AudioClock):
            self._clock.set_end(self._duration)
        if self._position > self._duration:
            self.seek(self._duration)

    def set_loop(self, start: float | None, end: float | None = None) -> None:
        self._loop = None if start is None or end is None or not end > start else (float(start), float(end))
        if self._clock is not None:
            self._clock.set_loop(self._loop)

    def set_speed(self, speed: float) -> None:
        if not speed > 0:
            raise ValueError(f"playback speed must be positive, got {speed}")
        was = self._playing
        self.pause()
        self._speed = float(speed)
        self._close_clock()
        if was:
            self.play()

    # --- transport ---------------------------------------------------------------------------------
    def play(self) -> None:
        if self._playing or self._duration <= 0:
            return
        if self._position >= self._duration - 1e-6 and self._loop is None:
            self._position = 0.0
        if self._clock is None:
            self._clock = self._make_clock()
        self._clock.set_loop(self._loop)
        self._clock.seek(self._position)
        try:
            self._clock.start()
        except Exception as e:  # PortAudio errors surface here on some hosts: fall back to silence
            self._clock.close()
            self._clock = self._silent(f"the audio device failed to start ({e})")
            self._clock.set_loop(self._loop)
            self._clock.seek(self._position)
            self._clock.start()
        self._playing = True
        self._timer.start()
        self.playing_changed.emit(True)

    def pause(self) -> None:
        if not self._playing:
            return
        self._position = self._clock.position()
        self._clock.stop()
        self._playing = False
        self._timer.stop()
        self.playing_changed.emit(False)
        self.position_changed.emit(self._position)

    def toggle(self) -> None:
        self.pause() if self._playing else self.play()

    def seek(self, seconds: float) -> None:
        self._position = float(min(max(0.0, seconds), self._duration))
        if self._clock is not None:
            self._clock.seek(self._position)
        self.position_changed.emit(self._position)

    def shutdown(self) -> None:
        self.pause()
        self._close_clock()

    # --- internals -----------------------------------------------------------------------------------
    def _silent(self, reason: str) -> _WallClock:
        clock = _WallClock()
        clock.speed = self._speed
        if reason != self.silent_reason:
            self.silent_reason = reason
            self.notice.emit(f"Playing silently: {reason}")
        return clock

    def _make_clock(self):
        if self._samples is None:
            return self._silent("no song is loaded")
        if self._speed != 1.0:
            return self._silent(f"at {self._speed:g}x speed the music is muted (the song is never stretched)")
        try:
            clock = _AudioClock(self._samples, self._sr, int(round(self._duration * self._sr)))
        except Exception as e:  # PortAudioError, OSError (no PortAudio library), ValueError (no device)
            return self._silent(f"no audio output device ({type(e).__name__}: {e})")
        self.silent_reason = None
        return clock

    def _close_clock(self) -> None:
        if self._clock is not None:
            self._clock.close()
            self._clock = None

    def _tick(self) -> None:
        pos = self._clock.position()
        if self._loop is None and pos >= self._duration:
            self._position = self._duration
            self._clock.stop()
            self._playing = False
            self._timer.stop()
            self.position_changed.emit(self._duration)
            self.playing_changed.emit(False)
            return
        self.position_changed.emit(pos)
