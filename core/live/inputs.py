"""Live inputs: PortAudio devices (through sounddevice), PulseAudio sources and a file played in real time.

:func:`list_inputs` names every input: each PortAudio device that records, and, where PulseAudio runs, each of
its sources (a sink's ``.monitor`` is "what this computer plays"), which are recorded through PortAudio's
``pulse`` device with ``PULSE_SOURCE`` naming the source. ``file:PATH`` (or the path of an audio file) plays the
file in real time as a stand-in device. :func:`open_input` gives an :class:`InputSource` whose ``start(sink)``
calls ``sink(block, arrival)`` from its own thread for every block: ``block`` mono float32 at
``source.rate``, ``arrival`` the ``time.perf_counter()`` at which its first sample reached the input (the
device's ADC time as PortAudio reports it). The sink must not block: it queues.

sounddevice is imported inside the functions, so importing :mod:`core` never loads it.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import threading
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path

import numpy as np

BLOCK_S = 0.02             # PortAudio block: 20 ms
# PortAudio's suggested input latency. Through ALSA's pulse plugin, "low" (a few ms) made the stream start 0.6-1.2 s
# late and report ADC times 0.6-0.7 s old on every block; 0.1 s started at once, blocks on time (measured on a
# PulseAudio null sink's monitor)
SUGGESTED_LATENCY_S = 0.1
RATES = (48000, 44100, 32000, 22050, 16000)
FILE_PREFIX = "file:"


class LiveInputError(ValueError):
    """An input that cannot be listed, opened or recorded; the message names it and the problem."""


@dataclass(frozen=True)
class InputInfo:
    name: str               # what --input takes
    kind: str               # "device" (PortAudio), "pulse" (a PulseAudio source) or "file"
    description: str
    channels: int
    rate: float             # the input's default sample rate


def _sounddevice():
    try:
        import sounddevice as sd
    except OSError as e:       # sounddevice raises OSError when the PortAudio library is missing
        raise LiveInputError(f"no audio input is available: PortAudio could not be loaded ({e}); install "
                             "PortAudio (Debian/Ubuntu: apt-get install libportaudio2)") from None
    return sd


def _pulse_sources() -> list[InputInfo]:
    if shutil.which("pactl") is None:
        return []
    try:
        out = subprocess.run(["pactl", "list", "short", "sources"], capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.TimeoutExpired):
        return []
    found = []
    for line in out.stdout.splitlines():
        cols = line.split("\t")
        if len(cols) < 4:
            continue
        spec = cols[3].split()          # e.g. "s16le 2ch 44100Hz"
        ch = next((int(c[:-2]) for c in spec if c.endswith("ch") and c[:-2].isdigit()), 2)
        rate = next((float(c[:-2]) for c in spec if c.endswith("Hz") and c[:-2].isdigit()), 44100.0)
        what = "what the sink plays" if cols[1].endswith(".monitor") else "a PulseAudio source"
        found.append(InputInfo(cols[1], "pulse", f"PulseAudio source ({what})", ch, rate))
    return found


def _pulse_device_index(sd) -> int | None:
    for i, d in enumerate(sd.query_devices()):
        if d["name"] == "pulse" and d["max_input_channels"] > 0:
            return i
    return None


def list_inputs() -> list[InputInfo]:
    """Every input by name: PortAudio's recording devices, then PulseAudio's sources (where PortAudio reaches
    PulseAudio). Raises :class:`LiveInputError` where PortAudio itself is missing."""
    sd = _sounddevice()
    devices = [InputInfo(d["name"], "device", f"PortAudio device ({sd.query_hostapis(d['hostapi'])['name']})",
                         int(d["max_input_channels"]), float(d["default_samplerate"]))
               for d in sd.query_devices() if d["max_input_channels"] > 0]
    pulse = _pulse_sources() if _pulse_device_index(sd) is not None else []
    taken = {d.name for d in devices}
    return devices + [p for p in pulse if p.name not in taken]


class InputSource(ABC):
    """An input being recorded: :meth:`start` a sink, :meth:`stop` it; ``rate`` and ``name`` say what it is."""

    name: str
    rate: int
    failure: str | None = None        # set when the input failed while recording (unplugged, ended)

    @abstractmethod
    def start(self, sink) -> None: ...

    @abstractmethod
    def stop(self) -> None: ...


class DeviceInput(InputSource):
    """A PortAudio input stream, mono (the channels mixed down)."""

    def __init__(self, info: InputInfo, rate: int | None = None):
        sd = _sounddevice()
        self._sd = sd
        self.name = info.name
        device = info.name
        if info.kind == "pulse":
            # PortAudio's "pulse" device records PulseAudio's default source unless PULSE_SOURCE names one; libpulse
            # reads it when the stream connects, so it is set for this stream only
            os.environ["PULSE_SOURCE"] = info.name
            device = _pulse_device_index(sd)
        self._channels = max(1, min(int(info.channels), 2))
        self.rate = self._rate(sd, device, info, rate)
        self._device = device
        self._stream = None
        self._lock = threading.Lock()

    def _rate(self, sd, device, info: InputInfo, rate: int | None) -> int:
        tried = [int(rate)] if rate else list(dict.fromkeys([int(info.rate)] + list(RATES)))
        errors = []
        for r in tried:
            try:
                sd.check_input_settings(device=device, channels=self._channels, dtype="float32", samplerate=r)
                return r
            except Exception as e:  # noqa: BLE001 - PortAudio raises PortAudioError or ValueError for a refused rate
                errors.append(f"{r} Hz: {e}")
        if rate:
            raise LiveInputError(f"the input {info.name!r} refuses the sample rate {rate} Hz ({errors[-1]}); its "
                                 f"own rate is {info.rate:g} Hz")
        raise LiveInputError(f"the input {info.name!r} refuses every sample rate tried "
                             f"({', '.join(str(r) for r in tried)} Hz): {errors[-1]}")

    def start(self, sink) -> None:
        sd = self._sd

        def callback(indata, frames, time_info, status):      # PortAudio's thread: no waiting here
            now = time.perf_counter()
            lag = 0.0
            try:
                lag = float(time_info.currentTime) - float(time_info.inputBufferAdcTime)
            except (AttributeError, TypeError, ValueError):
                pass
            if not 0.0 <= lag <= 2.0:
                lag = frames / self.rate
            block = indata.mean(axis=1) if indata.shape[1] > 1 else indata[:, 0]
            sink(np.array(block, dtype=np.float32), now - lag)

        def finished():
            if self._stream is not None and not getattr(self, "_stopping", False):
                self.failure = f"the input {self.name!r} stopped recording (unplugged, or its device went away)"

        try:
            self._stream = sd.InputStream(device=self._device, channels=self._channels, samplerate=self.rate,
                                          dtype="float32", blocksize=int(self.rate * BLOCK_S), latency=SUGGESTED_LATENCY_S,
                                          callback=callback, finished_callback=finished)
            self._stream.start()
        except Exception as e:  # noqa: BLE001 - PortAudioError and ValueError alike: the device would not open
            self._stream = None
            raise LiveInputError(f"the input {self.name!r} could not be opened at {self.rate} Hz: {e}") from None

    def stop(self) -> None:
        self._stopping = True
        stream, self._stream = self._stream, None
        if stream is not None:
            try:
                stream.stop()
                stream.close()
            except Exception:  # noqa: BLE001, S110 - a device that vanished must not stop the session keeping its work
                pass


class FileInput(InputSource):
    """An audio file played in real time as if it came from a device (blocks of :data:`BLOCK_S` on the clock);
    it ends at the file's end (``failure`` then says so)."""

    def __init__(self, path: str | os.PathLike, rate: int = 16000):
        from core.features.audio import AudioError, load_audio
        try:
            clip = load_audio(path, sr=int(rate))
        except AudioError as e:
            raise LiveInputError(f"the file input cannot be played: {e}") from None
        self.name = f"{FILE_PREFIX}{path}"
        self.rate = int(rate)
        self._samples = clip.samples
        self._thread = None
        self._stop = threading.Event()
        self.ended = False

    def start(self, sink) -> None:
        self._stop.clear()
        t0 = time.perf_counter()
        n = int(self.rate * BLOCK_S)

        def run():
            i = 0
            while not self._stop.is_set():
                due = t0 + (i + n) / self.rate       # a block is delivered once its last sample has "arrived"
                delay = due - time.perf_counter()
                if delay > 0:
                    self._stop.wait(delay)
                    continue
                block = self._samples[i:i + n]
                if block.size == 0:
                    self.failure = f"the file {self.name[len(FILE_PREFIX):]} has ended"
                    self.ended = True
                    return
                sink(block.astype(np.float32), t0 + i / self.rate)
                i += n
        self._thread = threading.Thread(target=run, name="live-file-input", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)


def open_input(name: str, rate: int | None = None) -> InputSource:
    """The input called ``name`` (as :func:`list_inputs` names it, or ``file:PATH``), ready to start."""
    if not name:
        raise LiveInputError("no input named: give one of `mofusion live --list`")
    if name.startswith(FILE_PREFIX) or (Path(name).suffix and Path(name).is_file()):
        return FileInput(name[len(FILE_PREFIX):] if name.startswith(FILE_PREFIX) else name, rate or 16000)
    inputs = list_inputs()
    if not inputs:
        raise LiveInputError("no audio input device was found (PortAudio lists none that records); connect one, "
                             "or play a file with --input file:PATH")
    exact = [i for i in inputs if i.name == name]
    near = exact or [i for i in inputs if name.lower() in i.name.lower()]
    if len(near) != 1:
        listed = ", ".join(repr(i.name) for i in inputs)
        why = "matches several inputs" if near else "is not among the inputs"
        raise LiveInputError(f"the input {name!r} {why}: {listed}")
    return DeviceInput(near[0], rate)
