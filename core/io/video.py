"""Video export: rendered frames + the music as an H.264/AAC MP4 that every player and editor opens.

Frames are streamed to ffmpeg (the binary bundled with ``imageio-ffmpeg``) as raw RGB, so a long dance
never sits in memory. Odd frame sizes are padded by one black row/column (H.264 in yuv420p needs even
sizes) rather than rescaled. The audio is re-encoded to AAC and ``-shortest`` ends the file with the
video: **audio longer than the video is cut**, shorter audio is padded with silence, so the file
always lasts exactly as long as its frames. ``audio_offset`` is the song time, in seconds, at the first video frame: positive
skips the start of the song, negative delays the song. The file is written under a temporary name
and renamed when complete.
"""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from core.io.atomic import atomic_write_with
from core.limits import check_regular_file


class VideoError(ValueError):
    """The video could not be written or read; the message says why."""


def _ffmpeg() -> str:
    import imageio_ffmpeg
    try:
        return imageio_ffmpeg.get_ffmpeg_exe()
    except RuntimeError as e:
        raise VideoError(f"no ffmpeg program found to encode video ({e})") from None


def _check_frame(frame, index: int, size: tuple[int, int] | None) -> np.ndarray:
    f = np.asarray(frame)
    if f.ndim != 3 or f.shape[2] != 3:
        raise VideoError(f"frame {index} has shape {f.shape}; expected (height, width, 3) RGB")
    if f.dtype != np.uint8:
        raise VideoError(f"frame {index} is {f.dtype}; expected uint8 RGB (0-255)")
    if size is not None and f.shape[:2] != size:
        raise VideoError(f"frame {index} is {f.shape[1]}x{f.shape[0]} but the video is {size[1]}x{size[0]}: "
                         "all frames must have the same size")
    return f


def _pad_even(f: np.ndarray) -> np.ndarray:
    h, w = f.shape[:2]
    if h % 2 == 0 and w % 2 == 0:
        return np.ascontiguousarray(f)
    out = np.zeros((h + h % 2, w + w % 2, 3), dtype=np.uint8)
    out[:h, :w] = f
    return out


def write_video(frames: Iterable[np.ndarray], fps: float, out_path: str | os.PathLike,
                audio_path: str | os.PathLike | None = None, audio_offset: float = 0.0,
                quality: float = 8.0) -> Path:
    """Encode ``frames`` (each ``(H, W, 3)`` uint8 RGB) at ``fps`` into an MP4, muxing ``audio_path`` if given.

    Returns the output path. See the module docstring for how audio length and offset are handled.
    """
    import imageio_ffmpeg

    if not (isinstance(fps, (int, float, np.number)) and float(fps) > 0):
        raise VideoError(f"fps must be a positive number, not {fps!r}")
    out_path = Path(out_path)
    if out_path.suffix.lower() not in (".mp4", ".m4v", ".mov"):
        raise VideoError(f"{out_path.name}: write an .mp4 (or .mov) file")
    if audio_path is not None:
        check_regular_file(audio_path, f"the audio file {audio_path}", VideoError)
    it = iter(frames)
    try:
        first = _check_frame(next(it), 0, None)
    except StopIteration:
        raise VideoError("there are no frames to write") from None
    size = first.shape[:2]
    padded = _pad_even(first)
    h, w = padded.shape[:2]
    _ffmpeg()  # fail early, in words, when no ffmpeg is available

    output_params = ["-movflags", "+faststart"]
    if audio_path is not None:
        filters = []
        if audio_offset > 0:
            filters.append(f"atrim=start={float(audio_offset):.6f},asetpts=PTS-STARTPTS")
        elif audio_offset < 0:
            filters.append(f"adelay={int(round(-audio_offset * 1000))}:all=1")
        # Pad with silence, then end with the video: the file always lasts exactly as long as the frames.
        filters.append("apad")
        # 48 kHz: AAC frames of 21 ms, so -shortest ends the audio within one video frame of the video.
        output_params += ["-af", ",".join(filters), "-ar", "48000", "-shortest"]

    count = 0

    def encode(temp: Path) -> None:
        nonlocal count
        gen = imageio_ffmpeg.write_frames(
            str(temp), (w, h), fps=float(fps), codec="libx264", pix_fmt_in="rgb24", pix_fmt_out="yuv420p",
            quality=quality, macro_block_size=1, ffmpeg_log_level="error", output_params=list(output_params),
            audio_path=None if audio_path is None else str(audio_path),
            audio_codec=None if audio_path is None else "aac")
        try:
            gen.send(None)
            gen.send(padded)
            count = 1
            for frame in it:
                gen.send(_pad_even(_check_frame(frame, count, size)))
                count += 1
        except (BrokenPipeError, OSError, RuntimeError) as e:
            gen.close()
            raise VideoError(f"ffmpeg failed while encoding {out_path.name}: {e}") from None
        except BaseException:
            gen.close()
            raise
        try:
            gen.close()
        except (OSError, RuntimeError) as e:
            raise VideoError(f"ffmpeg failed to finish {out_path.name}: {e}") from None
        if audio_path is not None:
            _trim_to_frames(temp, count / float(fps))

    if not out_path.parent.is_dir():
        raise VideoError(f"cannot write {out_path}: the folder {out_path.parent} does not exist")
    atomic_write_with(out_path, encode)
    return out_path


def _trim_to_frames(path: Path, seconds: float) -> None:
    """``-shortest`` sometimes lets padded audio run a few hundred ms past the last frame (ffmpeg buffers
    the audio filter); cut the file to the video's length by stream copy, so both tracks end together."""
    import subprocess
    tmp = path.with_name(path.stem + ".trim" + path.suffix)
    cmd = [_ffmpeg(), "-y", "-loglevel", "error", "-i", str(path), "-t", f"{seconds:.6f}", "-c", "copy",
           "-movflags", "+faststart", str(tmp)]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        tmp.unlink(missing_ok=True)
        raise VideoError(f"ffmpeg failed to trim {path.name}: {done.stderr.strip()[-300:]}")
    try:
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


# --- probing ------------------------------------------------------------------------------------

def _rate(text: str | None) -> float | None:
    if not text or text in ("0/0", "N/A"):
        return None
    if "/" in text:
        num, den = text.split("/", 1)
        return float(num) / float(den) if float(den) else None
    return float(text)


def _num(x) -> float | None:
    try:
        return float(x)
    except (TypeError, ValueError):
        return None


def _probe_ffprobe(ffprobe: str, path: Path) -> dict:
    cmd = [ffprobe, "-v", "error", "-show_entries",
           "format=duration:stream=codec_type,duration,nb_frames,avg_frame_rate,r_frame_rate", "-of", "json",
           str(path)]
    res = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if res.returncode != 0:
        raise VideoError(f"{path.name} is not a readable video: {res.stderr.strip() or 'ffprobe failed'}")
    info = json.loads(res.stdout or "{}")
    streams = info.get("streams", [])
    video = next((s for s in streams if s.get("codec_type") == "video"), None)
    audio = next((s for s in streams if s.get("codec_type") == "audio"), None)
    if video is None:
        raise VideoError(f"{path.name} has no video stream")
    fps = _rate(video.get("avg_frame_rate")) or _rate(video.get("r_frame_rate"))
    n_frames = video.get("nb_frames")
    vdur = _num(video.get("duration"))
    return {
        "duration": _num(info.get("format", {}).get("duration")) or vdur,
        "video_duration": vdur,
        "fps": fps,
        "n_frames": int(n_frames) if n_frames not in (None, "N/A") else None,
        "has_audio": audio is not None,
        "audio_duration": _num(audio.get("duration")) if audio else None,
    }


def _hms(text: str) -> float:
    h, m, s = text.split(":")
    return int(h) * 3600 + int(m) * 60 + float(s)


def _probe_ffmpeg(ffmpeg: str, path: Path) -> dict:
    """Without ffprobe: parse ``ffmpeg -i`` and decode the streams to a null sink for exact lengths."""
    res = subprocess.run([ffmpeg, "-hide_banner", "-i", str(path)], capture_output=True, text=True, check=False)
    err = res.stderr
    if "Stream" not in err:
        raise VideoError(f"{path.name} is not a readable video: {err.strip().splitlines()[-1] if err.strip() else ''}")
    m = re.search(r"Duration: (\d+:\d+:\d+(?:\.\d+)?)", err)
    duration = _hms(m.group(1)) if m else None
    vline = next((ln for ln in err.splitlines() if "Stream" in ln and "Video:" in ln), None)
    if vline is None:
        raise VideoError(f"{path.name} has no video stream")
    fm = re.search(r"([\d.]+) fps", vline)
    has_audio = any("Stream" in ln and "Audio:" in ln for ln in err.splitlines())

    def decoded(stream: str) -> tuple[float | None, int | None]:
        r = subprocess.run([ffmpeg, "-hide_banner", "-nostats", "-progress", "pipe:1", "-i", str(path), "-map",
                            stream, "-f", "null", "-"], capture_output=True, text=True, check=False)
        times = re.findall(r"out_time_us=(\d+)", r.stdout)
        frames = re.findall(r"frame=(\d+)", r.stdout)
        return (int(times[-1]) / 1e6 if times else None), (int(frames[-1]) if frames else None)

    vdur, n_frames = decoded("0:v:0")
    adur = decoded("0:a:0")[0] if has_audio else None
    fps = float(fm.group(1)) if fm else None
    if n_frames and fps:
        vdur = n_frames / fps
    return {"duration": duration, "video_duration": vdur, "fps": fps, "n_frames": n_frames,
            "has_audio": has_audio, "audio_duration": adur}


def probe_video(path: str | os.PathLike, use_ffprobe: bool | None = None) -> dict:
    """``{duration, video_duration, fps, n_frames, has_audio, audio_duration}`` of a video file.

    Uses ``ffprobe`` when it is installed (``use_ffprobe=None``), else parses ffmpeg's own output.
    """
    path = Path(path)
    check_regular_file(path, f"the video {path}", VideoError)
    ffprobe = shutil.which("ffprobe") if use_ffprobe in (None, True) else None
    if use_ffprobe and ffprobe is None:
        raise VideoError("ffprobe is not installed")
    if ffprobe:
        return _probe_ffprobe(ffprobe, path)
    return _probe_ffmpeg(_ffmpeg(), path)
