"""Every size limit of what MoFusion opens or runs, in one place.

Files are untrusted: projects, motions, checkpoints and songs are exchanged between people. Every reader
checks what a file *declares* (zip member sizes, ``.npy`` headers, frame and joint counts, nesting depth,
durations) against these limits before it allocates anything, and every request argument is checked
before any work starts, so a bad file or argument is refused in words instead of exhausting memory.

The values are generous for real work (an hour of audio; an hour of 30 fps mocap of a 46-joint rig, or a
quarter of an hour at 120 fps; 20 minutes of generated dance) and small enough that loading stays within a
desktop's memory.
``LIMITS`` lists them all; the README's table of limits is ``limits_table()`` (a test keeps them equal).

Helpers raise the caller's own error type: ``fail`` is a function from a message to the exception (for
example ``lambda m: MotionFormatError(m, path)``).
"""
from __future__ import annotations

import math
import os
import stat
from collections.abc import Callable
from dataclasses import dataclass

MiB, GiB = 1 << 20, 1 << 30


@dataclass(frozen=True)
class Limit:
    name: str           # the Python constant
    value: float
    unit: str           # "bytes", "frames", "s", ...
    what: str           # what is limited, for the README table


LIMITS: list[Limit] = []


def _limit(name: str, value, unit: str, what: str):
    LIMITS.append(Limit(name, value, unit, what))
    return value


# --- motion files (BVH, ASF/AMC, DeepMimic, joint-position .npy, AIST++, HumanML3D, Dance with Melody) ---
MOTION_FILE_BYTES = _limit("MOTION_FILE_BYTES", 512 * MiB, "bytes",
                           "size of one motion file (BVH, AMC, joint-position .npy)")
# JSON is parsed whole: real motion JSON takes 3-6 bytes of memory per byte of text
MOTION_JSON_BYTES = _limit("MOTION_JSON_BYTES", 16 * MiB, "bytes",
                           "size of one JSON motion (DeepMimic clip, Dance-with-Melody skeletons.json)")
PICKLE_BYTES = _limit("PICKLE_BYTES", 64 * MiB, "bytes", "one AIST++ motion pickle (unpickled whole, numbers only)")
MOTION_FRAMES = _limit("MOTION_FRAMES", 1_000_000, "frames", "frames in one motion file")
MOTION_JOINTS = _limit("MOTION_JOINTS", 1_000, "joints", "joints, bones or points of one skeleton")
# forward kinematics and resampling take about 400 bytes per joint and frame: 5 M is about 2 GB
MOTION_JOINT_FRAMES = _limit("MOTION_JOINT_FRAMES", 5_000_000, "joint-frames",
                             "frames x joints of one motion (an hour at 30 fps of a 46-joint rig)")
# float64 squares overflow past 1e154: a bound on every input number keeps the kinematics finite
MOTION_VALUE = _limit("MOTION_VALUE", 1e9, "", "magnitude of any number in a motion file (positions, offsets, angles)")
MOTION_SECONDS = _limit("MOTION_SECONDS", 3600.0, "s", "duration of one motion file")
HIERARCHY_DEPTH = _limit("HIERARCHY_DEPTH", 256, "levels", "nesting depth of a BVH joint hierarchy")
TEXT_LINE_CHARS = _limit("TEXT_LINE_CHARS", 1 * MiB, "characters",
                         "one line of a BVH or AMC file (read line by line)")
SMALL_FILE_BYTES = _limit("SMALL_FILE_BYTES", 4 * MiB, "bytes",
                          "project.json, checkpoint config.json, ASF skeleton, joint_names.json, HumanML3D captions,"
                          " .beats.json")

# --- arrays: .npy files and the .npy members of .npz archives ---------------------------------------------
NPY_HEADER_BYTES = _limit("NPY_HEADER_BYTES", 10_000, "bytes", "header of one .npy array (numpy's own default)")
ARRAY_BYTES = _limit("ARRAY_BYTES", 1 * GiB, "bytes", "one array declared in a .npy header or a zip member")

# --- zip archives: projects (.mofusion), autosaves, motion .npz -------------------------------------------
ZIP_MEMBERS = _limit("ZIP_MEMBERS", 10_000, "members", "entries of one zip archive (.mofusion, arrays.npz, .npz)")
ZIP_DIRECTORY_BYTES = _limit("ZIP_DIRECTORY_BYTES", 2 * MiB, "bytes", "the directory of one zip archive")
ZIP_TOTAL_BYTES = _limit("ZIP_TOTAL_BYTES", 4 * GiB, "bytes", "declared uncompressed size of all members together")
PROJECT_PINS = _limit("PROJECT_PINS", 10_000, "pins", "pins of one project")
PROJECT_CANDIDATES = _limit("PROJECT_CANDIDATES", 256, "motions", "candidates of one project")
PROJECT_HISTORY = _limit("PROJECT_HISTORY", 1_000, "motions", "history entries of one project")
PROJECT_FRAMES = _limit("PROJECT_FRAMES", 432_000, "frames", "frames of a project's motion (4 hours at 30 fps)")

# --- checkpoints -----------------------------------------------------------------------------------------
CHECKPOINT_BYTES = _limit("CHECKPOINT_BYTES", 4 * GiB, "bytes", "model.safetensors of one checkpoint")
SAFETENSORS_HEADER_BYTES = _limit("SAFETENSORS_HEADER_BYTES", 16 * MiB, "bytes", "JSON header of a safetensors file")
CHECKPOINT_TENSORS = _limit("CHECKPOINT_TENSORS", 100_000, "tensors", "tensors of one checkpoint")
MODEL_CARD_BYTES = _limit("MODEL_CARD_BYTES", 1 * MiB, "bytes", "MODEL_CARD.md of one checkpoint")

# --- audio and beats -------------------------------------------------------------------------------------
AUDIO_SECONDS = _limit("AUDIO_SECONDS", 3600.0, "s", "decoded audio, whatever max_seconds asks (one hour)")
AUDIO_DEFAULT_SECONDS = _limit("AUDIO_DEFAULT_SECONDS", 1200.0, "s", "decoded audio unless a caller asks for more")
AUDIO_CHANNELS = _limit("AUDIO_CHANNELS", 64, "channels", "channels of one audio file")
AUDIO_SOURCE_RATE = _limit("AUDIO_SOURCE_RATE", 768_000, "Hz", "sample rate of one audio file")
MIDI_BYTES = _limit("MIDI_BYTES", 1 * MiB, "bytes", "a tempo map (notes.mid)")
BEATS = _limit("BEATS", 200_000, "beats", "beats of one tempo map or .beats.json (an hour at 3000 BPM)")
TEMPO_BPM = (20.0, 400.0)   # a tempo the user types, taps or passes as --bpm (BPM, both ends allowed)

# --- generation requests (CLI, GUI, pipeline) ------------------------------------------------------------
REQUEST_SECONDS = _limit("REQUEST_SECONDS", 1200.0, "s", "--seconds of one generated motion (20 minutes)")
REQUEST_FRAMES = _limit("REQUEST_FRAMES", 36_000, "frames", "frames of one sampler request (20 minutes at 30 fps)")
STEPS = _limit("STEPS", 1000, "steps", "--steps (the schedule has 1000 timesteps)")
CANDIDATES = _limit("CANDIDATES", 256, "candidates", "--candidates of one request")
CANDIDATE_FRAMES = _limit("CANDIDATE_FRAMES", 360_000, "frames", "candidates x frames of one sampler request")
CANDIDATE_SECONDS = _limit("CANDIDATE_SECONDS", 12_000.0, "s", "--candidates x --seconds (360,000 frames at 30 fps)")
GUIDANCE = _limit("GUIDANCE", 20.0, "", "--guidance and --text-guidance (0 to this; 1 = plain conditioning)")
SEED = _limit("SEED", 2 ** 63 - 1, "", "--seed (0 to this)")
TEXT_CHARS = _limit("TEXT_CHARS", 1000, "characters", "a text prompt or caption (the text encoder reads 64 tokens)")


# --- helpers ---------------------------------------------------------------------------------------------
def fmt_bytes(n: float) -> str:
    """``13958643712`` -> ``"13.0 GiB"``; below 1 MiB exact, ``"10,000 bytes"``."""
    n = float(n)
    for unit, size in (("GiB", GiB), ("MiB", MiB)):
        if abs(n) >= size:
            return f"{n / size:.1f} {unit}"
    return f"{int(n):,} bytes"


def _fmt(value, unit: str) -> str:
    if unit == "bytes":
        return fmt_bytes(value)
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    text = f"{value:,}" if isinstance(value, int) else f"{value:g}"
    return f"{text} {unit}".strip()


def check_declared(declared, limit, what: str, fail: Callable[[str], Exception], unit: str = "") -> None:
    """Refuse a count or size a file declares (or a request asks for) above ``limit``.

    ``what`` names it in the message: "declares 3,000,000,000 frames; the limit is 1,000,000 frames".
    NaN and infinities are refused too.
    """
    try:
        too_big = not (declared <= limit)     # NaN compares False: refused
    except TypeError:
        raise fail(f"{what} is {declared!r}, not a number") from None
    if too_big:
        raise fail(f"{what} is {_fmt(declared, unit)}; the limit is {_fmt(limit, unit)}")


def file_kind(mode: int) -> str:
    """What a path whose ``st_mode`` is ``mode`` is, in words: "a folder", "a named pipe (FIFO)", ..."""
    for test, words in ((stat.S_ISREG, "a regular file"), (stat.S_ISDIR, "a folder"),
                        (stat.S_ISFIFO, "a named pipe (FIFO)"), (stat.S_ISCHR, "a character device"),
                        (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return words
    return "not a regular file"


def check_regular(st: os.stat_result, what: str, fail: Callable[[str], Exception]) -> os.stat_result:
    """Refuse anything but a regular file: reading a FIFO or a device never ends, or waits for a writer."""
    if not stat.S_ISREG(st.st_mode):
        raise fail(f"{what} is {file_kind(st.st_mode)}, not a regular file")
    return st


def check_regular_file(path: str | os.PathLike, what: str, fail: Callable[[str], Exception]) -> os.stat_result:
    """``os.stat(path)`` of a regular file; anything else (missing, a folder, a FIFO, ``/dev/zero``) is
    refused by ``fail`` with what it is. Never opens the path, so it never blocks."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise fail(f"{what} does not exist") from None
    except OSError as e:
        raise fail(f"cannot read {what}: {e.strerror or e}") from None
    return check_regular(st, what, fail)


def check_file_size(path: str | os.PathLike, limit: int, what: str, fail: Callable[[str], Exception]) -> int:
    """The size of the regular file ``path`` in bytes, refused before reading when it is above ``limit``."""
    size = check_regular_file(path, what, fail).st_size
    if size > limit:
        raise fail(f"{what} is {fmt_bytes(size)}; the limit is {fmt_bytes(limit)}")
    return size


def check_values(values, what: str, fail: Callable[[str], Exception]) -> None:
    """Refuse NaN, infinities and magnitudes above ``MOTION_VALUE`` in the numeric array ``values``, without
    a copy of it (its minimum and maximum bound every magnitude)."""
    import numpy as np

    a = np.asarray(values)
    if a.dtype.kind not in "biuf":
        with np.errstate(invalid="ignore", over="ignore"):
            a = np.asarray(a, dtype=np.float64)
    if a.dtype.kind == "f" and not np.isfinite(a).all():
        raise fail(f"{what} contains NaN or infinite values")
    if a.size:
        top = max(abs(float(a.min())), abs(float(a.max())))
        if top > MOTION_VALUE:
            raise fail(f"{what} holds a value of {top:.3g}; the limit is {MOTION_VALUE:g}")


def check_resampled(duration: float, fps, joints: int, fail: Callable[[str], Exception]) -> None:
    """Refuse resampling a motion of ``duration`` seconds to ``fps`` when the result, ``joints`` wide, would
    exceed ``MOTION_JOINT_FRAMES`` (a 1000 s motion asked for at 10^6 fps)."""
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not (math.isfinite(fps) and fps > 0):
        raise fail(f"the frame rate must be a positive number, not {fps!r}")
    n = math.floor(duration * fps + 1e-6) + 1
    check_declared(n * joints, MOTION_JOINT_FRAMES,
                   f"resampled to {fps:g} fps, the motion's frames x joints ({n:,} x {joints})", fail)


def array_bytes(shape, itemsize: int) -> int:
    """Bytes an array of ``shape`` takes (exact integers: no overflow for absurd declared shapes)."""
    return math.prod(int(d) for d in shape) * int(itemsize)


def limits_table() -> str:
    """The README's table of limits (Markdown)."""
    rows = ["| limit | value | what it bounds |", "|---|---|---|"]
    rows += [f"| `{x.name}` | {_fmt(x.value, x.unit)} | {x.what} |" for x in LIMITS]
    return "\n".join(rows)
