"""Audio loading and the model's log-Mel features.

Loading is content-based and memory-bounded: the length is checked from the header before anything is
decoded, the file is decoded block by block and resampled with a streaming resampler into one preallocated
array, so the peak memory is the 16 kHz mono result plus one block, whatever the source format.

libsndfile (soundfile) reads WAV, FLAC, Ogg Vorbis/Opus, MP3, AIFF and more; anything it lacks (AAC/M4A,
WMA, ...) is decoded by ffmpeg (the binary bundled with imageio-ffmpeg, else one on PATH), also streamed.
"""
from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from core.limits import AUDIO_CHANNELS, AUDIO_DEFAULT_SECONDS, AUDIO_SECONDS, AUDIO_SOURCE_RATE

# The paper's music features (Sec. 3.3): 16 kHz, 80 log-Mel bands, hop 512, fmin 0, fmax 8 kHz.
SR = 16000
N_MELS = 80
HOP = 512
N_FFT = 2048
FMIN = 0.0
FMAX = 8000.0
AUDIO_FPS = SR / HOP  # 31.25 mel frames per second

# log_mel is 10*log10(max(power, AMIN)) with an absolute reference of 1.0 and no top_db clipping, so values
# mean the same thing in every clip; digital silence is exactly SILENCE_DB in every band.
AMIN = 1e-10
SILENCE_DB = float(10.0 * np.log10(AMIN))  # -100 dB

DEFAULT_MAX_SECONDS = AUDIO_DEFAULT_SECONDS
# A hard cap that max_seconds=None cannot lift: one hour at 16 kHz mono float32 is 230 MB of samples and a
# 113k-frame mel; anything longer is not a dance and would only exhaust memory.
HARD_MAX_SECONDS = AUDIO_SECONDS
# Peaks below -80 dBFS (under 16-bit dither) count as silence: callers warn instead of conditioning on it.
SILENCE_PEAK = 1e-4

_BLOCK_FRAMES = 1 << 16      # source frames decoded per block
_MEL_CHUNK_FRAMES = 2048     # STFT frames per chunk in log_mel (about 65 s at 16 kHz)


class AudioError(ValueError):
    """Any problem with an audio (or tempo-map) file; the message names the file and the problem."""


@dataclass
class AudioClip:
    """Mono float32 samples at ``sr`` plus what the source was (for display and checks)."""

    samples: np.ndarray
    sr: int
    path: str | None = None
    source_sr: int | None = None
    source_channels: int = 1
    # the beat tracker's analysis of these samples, made on first use (core.features.beats.clip_analysis); a copy
    # of the clip (dataclasses.replace) starts without it
    _beat_analysis: object = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self):
        self.samples = np.ascontiguousarray(self.samples, dtype=np.float32)
        if self.samples.ndim != 1:
            raise AudioError(f"audio samples must be mono (1-D), got shape {self.samples.shape}")
        if self.sr <= 0:
            raise AudioError(f"sample rate must be positive, got {self.sr}")
        if self.source_sr is None:
            self.source_sr = self.sr

    @property
    def duration(self) -> float:
        return len(self.samples) / float(self.sr)

    @property
    def peak(self) -> float:
        return float(np.max(np.abs(self.samples))) if len(self.samples) else 0.0

    @property
    def is_silent(self) -> bool:
        """True when the whole clip is below -80 dBFS: it loads, but music conditioning on it is meaningless."""
        return self.peak < SILENCE_PEAK


# ----------------------------------------------------------------------------------------------- loading


def _fmt_s(seconds: float) -> str:
    return f"{seconds:.1f}".rstrip("0").rstrip(".")


_NOT_AUDIO_MAGIC = (
    (b"\x89PNG", "a PNG image"),
    (b"\xff\xd8\xff", "a JPEG image"),
    (b"GIF8", "a GIF image"),
    (b"%PDF", "a PDF document"),
    (b"PK\x03\x04", "a ZIP archive"),
    (b"MThd", "a MIDI file of notes, not sound"),
    (b"\x1f\x8b", "a gzip archive"),
    (b"\x7fELF", "a program"),
)


def _sniff(head: bytes) -> tuple[str, str | None]:
    """Classify the first bytes: ('audio', kind) for a known audio container, ('other', what) for a known
    non-audio type, ('unknown', None) otherwise."""
    if head[:4] in (b"RIFF", b"RIFX", b"RF64") and head[8:12] in (b"WAVE", b"AVI "):
        return ("audio", "WAV") if head[8:12] == b"WAVE" else ("other", "an AVI video")
    if head[:4] == b"FORM" and head[8:12] in (b"AIFF", b"AIFC"):
        return "audio", "AIFF"
    for magic, kind in ((b"fLaC", "FLAC"), (b"OggS", "Ogg"), (b"ID3", "MP3"), (b"caff", "CAF"),
                        (b"wvpk", "WavPack"), (b".snd", "AU"), (b"\x30\x26\xb2\x75", "WMA")):
        if head.startswith(magic):
            return "audio", kind
    if head[4:8] == b"ftyp":
        return "audio", "MP4/M4A"
    if len(head) >= 2 and head[0] == 0xFF and (head[1] & 0xE0) == 0xE0 and (head[1] & 0x06) != 0:
        return "audio", "MPEG audio"
    for magic, what in _NOT_AUDIO_MAGIC:
        if head.startswith(magic):
            return "other", what
    if head[:2] == b"BM" and len(head) >= 14 and int.from_bytes(head[2:6], "little") > 54:
        return "other", "a BMP image"
    if head and _looks_like_text(head):
        return "other", "text"
    return "unknown", None


def _looks_like_text(head: bytes) -> bool:
    try:
        text = head.decode("utf-8")
    except UnicodeDecodeError:
        # A cut in the middle of a multi-byte character at the end is still text.
        try:
            text = head[:-3].decode("utf-8")
        except UnicodeDecodeError:
            return False
    printable = sum(ch.isprintable() or ch in "\r\n\t" for ch in text)
    return printable >= 0.95 * max(len(text), 1)


def _resolve_limit(max_seconds: float | None) -> float:
    if max_seconds is None:
        return HARD_MAX_SECONDS
    if not max_seconds > 0:
        raise ValueError(f"max_seconds must be positive, got {max_seconds}")
    if max_seconds > HARD_MAX_SECONDS:
        raise ValueError(
            f"max_seconds={_fmt_s(max_seconds)} is above the hard limit of {_fmt_s(HARD_MAX_SECONDS)} s "
            "(one hour); split longer recordings")
    return float(max_seconds)


def _too_long(path: str, seconds: float, limit: float) -> AudioError:
    hint = ("split the recording" if limit >= HARD_MAX_SECONDS else
            f"trim it, or pass a larger max_seconds (at most {_fmt_s(HARD_MAX_SECONDS)} s)")
    kind = "hard limit" if limit >= HARD_MAX_SECONDS else "limit"
    return AudioError(f"{path} is {_fmt_s(seconds)} s long; the {kind} is {_fmt_s(limit)} s: {hint}")


def _check_stream(path: str, src_sr: int, channels: int) -> None:
    """Sample rate and channel count against the limits, before a block is decoded (a block holds
    ``_BLOCK_FRAMES`` frames of every channel)."""
    if not 1 <= src_sr <= AUDIO_SOURCE_RATE:
        raise AudioError(f"{path} declares a sample rate of {src_sr} Hz; MoFusion reads 1 Hz to "
                         f"{AUDIO_SOURCE_RATE:,} Hz")
    if channels > AUDIO_CHANNELS:
        raise AudioError(f"{path} declares {channels} channels; the limit is {AUDIO_CHANNELS}")


class _Sink:
    """Mono blocks at the source rate in, resampled samples out into one preallocated array."""

    def __init__(self, path: str, src_sr: int, sr: int, expected_src_frames: int, limit: float):
        import soxr

        self.path, self.src_sr, self.sr, self.limit = path, src_sr, sr, limit
        self.n_in = 0
        self._stream = None if src_sr == sr else soxr.ResampleStream(src_sr, sr, 1, dtype="float32",
                                                                     quality="HQ")
        cap = int(math.ceil(max(expected_src_frames, 0) * sr / src_sr)) + 64
        self._buf = np.empty(cap, dtype=np.float32)
        self._n_out = 0

    def _append(self, y: np.ndarray) -> None:
        need = self._n_out + len(y)
        if need > len(self._buf):  # the header under-reported the length: grow geometrically
            grown = np.empty(max(need, int(len(self._buf) * 1.5) + 1), dtype=np.float32)
            grown[: self._n_out] = self._buf[: self._n_out]
            self._buf = grown
        self._buf[self._n_out: need] = y
        self._n_out = need

    def feed(self, mono: np.ndarray) -> None:
        bad = ~np.isfinite(mono)
        if bad.any():
            at = (self.n_in + int(np.argmax(bad))) / self.src_sr
            raise AudioError(f"{self.path} contains NaN or infinite sample values (first at {at:.2f} s); "
                             "the file is corrupt or was written from broken data")
        self.n_in += len(mono)
        if self.n_in > self.limit * self.src_sr + 1:
            raise _too_long(self.path, self.n_in / self.src_sr, self.limit)
        self._append(mono if self._stream is None else self._stream.resample_chunk(mono))

    def finish(self) -> np.ndarray:
        if self._stream is not None:
            self._append(self._stream.resample_chunk(np.zeros(0, np.float32), last=True))
        # Same length convention as librosa.resample: ceil(n * sr / src_sr).
        n = int(math.ceil(self.n_in * self.sr / self.src_sr))
        out = self._buf[: min(n, self._n_out)]
        if len(out) < n:
            out = np.concatenate([out, np.zeros(n - len(out), np.float32)])
        return out.copy() if len(self._buf) > 2 * max(len(out), 1) else out


_WAV_SIZE_RE = re.compile(r"data : (\d+) \(should be (\d+)\)")


def _ogg_is_cut(path: str, size: int) -> bool:
    """True when the last Ogg page is incomplete (the file was cut off); libsndfile silently plays the rest."""
    with open(path, "rb") as f:
        f.seek(max(0, size - 70000))
        tail = f.read()
    pos = tail.rfind(b"OggS")
    if pos < 0 or len(tail) - pos < 27:
        return True
    n_seg = tail[pos + 26]
    if len(tail) - pos < 27 + n_seg:
        return True
    body = sum(tail[pos + 27: pos + 27 + n_seg])
    return pos + 27 + n_seg + body > len(tail)


def _open_soundfile(path: str):
    import soundfile as sf

    try:
        return sf.SoundFile(path)
    except (sf.LibsndfileError, RuntimeError, TypeError):
        return None


def _load_soundfile(f, path: str, size: int, sr: int, limit: float, offset: float,
                    duration: float | None) -> AudioClip:
    import soundfile as sf

    src_sr, channels, frames = int(f.samplerate), int(f.channels), int(f.frames)
    try:
        _check_stream(path, src_sr, channels)
    except AudioError:
        f.close()
        raise
    fmt = f.format
    if fmt == "WAV" or fmt == "WAVEX" or fmt == "RF64":
        m = _WAV_SIZE_RE.search(f.extra_info or "")
        if m and int(m.group(1)) > int(m.group(2)) and int(m.group(1)) < 0xFFFFFFF0:
            raise AudioError(f"{path} is truncated: its header announces {int(m.group(1))} bytes of audio "
                             f"but only {int(m.group(2))} are there")
    if fmt == "OGG" and _ogg_is_cut(path, size):
        raise AudioError(f"{path} is truncated: its last Ogg page is incomplete (the file was cut off)")
    total = frames / src_sr if src_sr else 0.0
    start = int(round(offset * src_sr))
    if start > frames:
        raise AudioError(f"{path}: offset {_fmt_s(offset)} s is past the end of the audio ({_fmt_s(total)} s)")
    want = frames - start if duration is None else min(frames - start, int(round(duration * src_sr)))
    if want / max(src_sr, 1) > limit:
        raise _too_long(path, want / src_sr, limit)
    sink = _Sink(path, src_sr, sr, want, limit)
    try:
        if start:
            f.seek(start)
        left = want
        while left > 0:
            block = f.read(min(_BLOCK_FRAMES, left), dtype="float32", always_2d=True)
            if len(block) == 0:
                break
            left -= len(block)
            with np.errstate(invalid="ignore", over="ignore"):     # damaged samples: refused by feed
                mono = block[:, 0].copy() if channels == 1 else block.mean(axis=1, dtype=np.float32)
            sink.feed(mono)
    except sf.LibsndfileError as exc:
        at = sink.n_in / src_sr + offset
        raise AudioError(f"{path} is truncated or damaged: decoding stopped at {at:.1f} s of "
                         f"{_fmt_s(total)} s ({exc.error_string})") from None
    finally:
        f.close()
    # MP3 headers estimate the length (from the bitrate); every other format states it exactly.
    slack = max(int(0.02 * want), 4096) if fmt == "MP3" else 16
    if sink.n_in < want - slack:
        raise AudioError(f"{path} is truncated: its header announces {_fmt_s(total)} s but only "
                         f"{_fmt_s(offset + sink.n_in / src_sr)} s of audio could be decoded")
    samples = sink.finish()
    if len(samples) == 0:
        raise AudioError(f"{path} contains no audio samples (0 s long)")
    return AudioClip(samples, sr, path, src_sr, channels)


def _ffmpeg_exe() -> str | None:
    try:
        import imageio_ffmpeg

        return imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError):
        return shutil.which("ffmpeg")


_DUR_RE = re.compile(r"Duration:\s*(\d+):(\d+):(\d+(?:\.\d+)?)")
_AUDIO_RE = re.compile(r"Stream #\S+.*?: Audio: ([^,\s]+)[^,]*, (\d+) Hz, ([^,]+)")


def _channels_from_layout(layout: str) -> int:
    layout = layout.strip()
    named = {"mono": 1, "stereo": 2, "2.1": 3, "3.0": 3, "quad": 4, "4.0": 4, "5.0": 5, "5.1": 6, "6.1": 7,
             "7.1": 8}
    base = layout.split("(")[0]
    if base in named:
        return named[base]
    m = re.match(r"(\d+) channels", layout)
    return int(m.group(1)) if m else 0


def _load_ffmpeg(path: str, sr: int, limit: float, offset: float, duration: float | None,
                 sniffed: str, what: str | None) -> AudioClip:
    exe = _ffmpeg_exe()
    if exe is None:
        raise AudioError(f"{path} is in a format ({what or 'unknown'}) that libsndfile cannot read, and no "
                         "ffmpeg was found to decode it: pip install imageio-ffmpeg, or convert it to WAV/FLAC")
    probe = subprocess.run([exe, "-hide_banner", "-nostdin", "-i", path], capture_output=True, text=True,
                           errors="replace", timeout=60)
    err = probe.stderr
    audio = _AUDIO_RE.search(err)
    if audio is None:
        if sniffed == "audio":
            last = err.strip().splitlines()[-1] if err.strip() else "no audio stream"
            raise AudioError(f"{path} is truncated or damaged: no decodable audio stream ({last})")
        raise AudioError(f"{path} is not an audio file (no decoder recognises its content)")
    src_sr, channels = int(audio.group(2)), _channels_from_layout(audio.group(3))
    _check_stream(path, src_sr, channels)
    m = _DUR_RE.search(err)
    total = int(m.group(1)) * 3600 + int(m.group(2)) * 60 + float(m.group(3)) if m else None
    want = None
    if total is not None:
        if offset > total:
            raise AudioError(f"{path}: offset {_fmt_s(offset)} s is past the end of the audio ({_fmt_s(total)} s)")
        want = total - offset if duration is None else min(total - offset, duration)
        if want > limit:
            raise _too_long(path, want, limit)
    cmd = [exe, "-hide_banner", "-nostdin", "-v", "error"]
    if offset:
        cmd += ["-ss", f"{offset:.6f}"]
    if duration is not None:
        cmd += ["-t", f"{duration:.6f}"]
    cmd += ["-i", path, "-map", "0:a:0", "-ac", "1", "-ar", str(sr), "-f", "f32le", "pipe:1"]
    # The resampling is ffmpeg's; the sink only checks values and the limit (sr -> sr is a pass-through).
    sink = _Sink(path, sr, sr, int((want if want is not None else 60.0) * sr), limit)
    with tempfile.TemporaryFile() as errf:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=errf)
        rest = b""
        try:
            while True:
                chunk = proc.stdout.read(1 << 20)
                if not chunk:
                    break
                chunk = rest + chunk
                usable = len(chunk) - len(chunk) % 4
                rest = chunk[usable:]
                sink.feed(np.frombuffer(chunk[:usable], dtype="<f4").astype(np.float32))
        finally:
            proc.stdout.close()
            if proc.poll() is None:
                proc.kill()
            rc = proc.wait()
        errf.seek(0)
        message = errf.read().decode("utf-8", "replace").strip()
    if rc != 0 or (message and sink.n_in == 0):
        last = message.splitlines()[-1] if message else f"ffmpeg exit status {rc}"
        raise AudioError(f"{path} is truncated or damaged: ffmpeg could not decode it ({last})")
    samples = sink.finish()
    if len(samples) == 0:
        raise AudioError(f"{path} contains no audio samples (0 s long)")
    return AudioClip(samples, sr, path, src_sr, channels or 1)


def load_audio(path: str | os.PathLike, sr: int = SR, max_seconds: float | None = DEFAULT_MAX_SECONDS,
               offset: float = 0.0, duration: float | None = None) -> AudioClip:
    """Load an audio file as a mono float32 clip at ``sr`` Hz, identifying the format by content.

    ``max_seconds`` bounds what is decoded (checked from the header first); ``None`` means the hard limit
    ``HARD_MAX_SECONDS`` (one hour), which no call can exceed. ``offset``/``duration`` (seconds) load an
    excerpt without decoding the rest. Raises :class:`AudioError` naming the file and the problem.
    Silent files load; check ``clip.is_silent``.
    """
    if not isinstance(sr, (int, np.integer)) or not 1000 <= int(sr) <= 384000:
        raise ValueError(f"sample rate must be an integer between 1000 and 384000 Hz, got {sr!r}")
    sr = int(sr)
    limit = _resolve_limit(max_seconds)
    if offset < 0:
        raise ValueError(f"offset must be >= 0 seconds, got {offset}")
    if duration is not None and not duration > 0:
        raise ValueError(f"duration must be positive seconds, got {duration}")
    path = os.fspath(path)
    p = Path(path)
    if not p.exists():
        raise AudioError(f"audio file not found: {path}")
    if p.is_dir():
        raise AudioError(f"{path} is a folder, not an audio file")
    size = p.stat().st_size
    if size == 0:
        raise AudioError(f"{path} is empty (0 bytes)")
    with open(path, "rb") as fh:
        head = fh.read(64)
    sniffed, what = _sniff(head)
    if sniffed == "other":
        raise AudioError(f"{path} is not an audio file (it looks like {what})")
    f = _open_soundfile(path)
    if f is not None:
        return _load_soundfile(f, path, size, sr, limit, offset, duration)
    if sniffed == "audio" and what in ("WAV", "AIFF", "FLAC", "Ogg", "CAF", "AU"):
        # libsndfile reads these formats: failing to open one means its header is cut or broken.
        raise AudioError(f"{path} is truncated or damaged: its {what} header cannot be read "
                         f"(the file is {size} bytes)")
    return _load_ffmpeg(path, sr, limit, offset, duration, sniffed, what)


# ----------------------------------------------------------------------------------------------- features


def _check_mono(samples) -> np.ndarray:
    y = np.asarray(samples, dtype=np.float32)
    if y.ndim != 1:
        raise ValueError(f"expected mono samples (1-D), got shape {y.shape}; mix to mono first")
    if not np.isfinite(y).all():
        raise ValueError("samples contain NaN or infinite values")
    return y


def _mel_power(y: np.ndarray, sr: int, n_fft: int, hop: int, n_mels: int, fmin: float,
               fmax: float) -> np.ndarray:
    """Mel power spectrogram (n_mels, 1 + len(y)//hop), identical to librosa.feature.melspectrogram with
    centred zero-padded frames, computed in chunks of STFT frames so memory stays bounded on long songs.
    The filterbank and STFT are librosa's in numpy (``spectral.py``): importing librosa's costs seconds."""
    from .spectral import mel_basis, stft_power

    basis = mel_basis(sr, n_fft, n_mels, fmin, fmax)
    n_frames = 1 + len(y) // hop
    padded = np.pad(y, (n_fft // 2, n_fft // 2))
    out = np.empty((n_mels, n_frames), dtype=np.float32)
    for f0 in range(0, n_frames, _MEL_CHUNK_FRAMES):
        f1 = min(n_frames, f0 + _MEL_CHUNK_FRAMES)
        seg = padded[f0 * hop: (f1 - 1) * hop + n_fft]
        out[:, f0:f1] = basis @ stft_power(seg, n_fft, hop)
    return out


def log_mel(samples, sr: int = SR) -> np.ndarray:
    """The model's music features: (T, 80) float32, T = 1 + len // 512 at 16 kHz (31.25 frames/s).

    Mel power (n_fft 2048, hop 512, 80 Slaney bands over 0-8 kHz, centred frames) in dB with an absolute
    reference: 10*log10(max(power, 1e-10)); silence is -100 dB. Input at another rate is resampled to 16 kHz
    first, so the frame rate never changes.
    """
    y = _check_mono(samples)
    if sr != SR:
        import librosa

        y = librosa.resample(y, orig_sr=sr, target_sr=SR, res_type="soxr_hq").astype(np.float32)
    power = _mel_power(y, SR, N_FFT, HOP, N_MELS, FMIN, FMAX)
    db = 10.0 * np.log10(np.maximum(power, AMIN))
    # float32 log10(1e-10) is -100.00001: clamp so the silence floor is exactly SILENCE_DB, like the padding.
    return np.ascontiguousarray(np.maximum(db, np.float32(SILENCE_DB)).T, dtype=np.float32)


def mel_frames_for(n_motion_frames: int, motion_fps: float = 30.0) -> int:
    """Mel frames covering n motion frames: ceil(n * 31.25 / motion_fps) (tolerant of float round-off)."""
    return int(math.ceil(n_motion_frames * AUDIO_FPS / motion_fps - 1e-9))


def mel_window(mel: np.ndarray, start_seconds: float, n_motion_frames: int,
               motion_fps: float = 30.0) -> np.ndarray:
    """The mel frames conditioning a motion window that starts at song time ``start_seconds``.

    Starts at frame round(start * 31.25) and spans ``mel_frames_for(n_motion_frames, motion_fps)`` frames;
    past the end of the song it is padded with the mel of silence (SILENCE_DB).
    """
    mel = np.asarray(mel, dtype=np.float32)
    if mel.ndim != 2 or mel.shape[1] != N_MELS:
        raise ValueError(f"expected a (T, {N_MELS}) log-Mel array, got shape {mel.shape}")
    if start_seconds < 0:
        raise ValueError(f"start_seconds must be >= 0, got {start_seconds}")
    if n_motion_frames < 0 or motion_fps <= 0:
        raise ValueError(f"need n_motion_frames >= 0 and motion_fps > 0, got {n_motion_frames}, {motion_fps}")
    la = mel_frames_for(n_motion_frames, motion_fps)
    start = int(round(start_seconds * AUDIO_FPS))
    out = np.full((la, N_MELS), SILENCE_DB, dtype=np.float32)
    piece = mel[start: start + la]
    out[: len(piece)] = piece
    return out


def waveform_peaks(samples, n_bins: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-bin (min, max) of the waveform for drawing a timeline: ``n_bins`` nearly equal bins, vectorised.

    With fewer samples than bins each bin holds the nearest sample; an empty signal gives zeros.
    """
    if int(n_bins) != n_bins or n_bins < 1:
        raise ValueError(f"n_bins must be a positive integer, got {n_bins!r}")
    n_bins = int(n_bins)
    y = np.asarray(samples, dtype=np.float32)
    if y.ndim != 1:
        raise ValueError(f"expected mono samples (1-D), got shape {y.shape}")
    if len(y) == 0:
        return np.zeros(n_bins, np.float32), np.zeros(n_bins, np.float32)
    starts = (np.arange(n_bins, dtype=np.int64) * len(y)) // n_bins
    # reduceat gives y[start] for an empty bin (start == next start), which is what we want.
    return np.minimum.reduceat(y, starts), np.maximum.reduceat(y, starts)
