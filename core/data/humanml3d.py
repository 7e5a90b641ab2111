"""HumanML3D: joint positions with captions -> SMPL22 clips.

Layout of a HumanML3D root::

    new_joints/<id>.npy    (T, 22, 3) float, SMPL22 order, Y-up, metres, 20 fps
    texts/<id>.txt         one caption a line: "caption#token/POS token/POS ...#start#end"
                           start/end in seconds of a sub-clip; 0.0#0.0 (or NaN) means the whole clip
    train.txt, val.txt, test.txt (also train_val.txt, all.txt)   one id a line

``HumanML3DDataset.load(id)`` returns ONE clip, the whole motion, whose ``texts`` are the captions of the
whole clip; captions of sub-clips are kept in ``meta['subclip_captions']`` as ``[caption, start, end]``.
``load_subclips(id)`` returns one clip per distinct caption span (the whole clip included when it has
captions), each with the captions of that span, the way HumanML3D's own loader cuts them
(``motion[int(start * 20):int(end * 20)]``). Motions are re-normalised like every loader (face +Z at frame
0, root over the origin, lowest foot on the floor), which leaves HumanML3D's own normalisation unchanged
up to its choice of facing vector.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from core.data.clip import MotionClip
from core.data.format_error import MotionFormatError
from core.data.positions_npy import read_positions
from core.data.retarget import RetargetError, output_times, retarget_positions
from core.data.rotations import resample_linear
from core.io.plain_json import json_safe
from core.limits import SMALL_FILE_BYTES, TEXT_CHARS, check_file_size, check_resampled, check_values
from core.skeleton import SMPL22

SOURCE_FPS = 20.0
_IDENTITY = {n: n for n in SMPL22.joint_names}


def _read_text(path: Path, what: str) -> str:
    check_file_size(path, SMALL_FILE_BYTES, what, lambda m: MotionFormatError(m, path))
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise MotionFormatError(f"{what} is not UTF-8 text", path) from None
    except OSError as e:
        raise MotionFormatError(f"cannot read {what} ({e.strerror or e})", path) from None


def read_captions(path: str | Path) -> list[tuple[str, float, float]]:
    """``(caption, start_s, end_s)`` per line; (0, 0) means the whole clip."""
    path = Path(path)
    out = []
    for ln, raw in enumerate(_read_text(path, "the caption file").splitlines(), start=1):
        s = raw.strip()
        if not s:
            continue
        parts = s.rsplit("#", 3)
        if len(parts) != 4:
            raise MotionFormatError("a caption line is 'caption#tokens#start#end'", path, ln)
        caption, _tokens, a, b = parts
        try:
            start, end = float(a), float(b)
        except ValueError:
            raise MotionFormatError(f"start/end {a!r}/{b!r} are not numbers (seconds)", path, ln) from None
        start = 0.0 if math.isnan(start) else start
        end = 0.0 if math.isnan(end) else end
        if start < 0 or end < 0 or (end != 0 and end <= start) or math.isinf(end):
            raise MotionFormatError(f"sub-clip span {start}..{end} s is not a valid interval", path, ln)
        if len(caption.strip()) > TEXT_CHARS:
            raise MotionFormatError(f"the caption is {len(caption.strip()):,} characters long; the limit is "
                                    f"{TEXT_CHARS:,}", path, ln)
        if caption.strip():
            out.append((caption.strip(), start, end))
    return out


class HumanML3DDataset:
    """A HumanML3D folder: ``split(name)`` -> ids; ``load(id)`` / ``load_subclips(id)`` -> MotionClips."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        if not (self.root / "new_joints").is_dir():
            raise FileNotFoundError(f"HumanML3D root {self.root} has no new_joints/ folder")

    def split(self, name: str) -> list[str]:
        f = self.root / f"{name}.txt"
        if not f.is_file():
            raise FileNotFoundError(f"HumanML3D split file {f.name} not found in {self.root}")
        return [ln.strip() for ln in _read_text(f, "the split file").splitlines() if ln.strip()]

    def _positions(self, motion_id: str) -> tuple[np.ndarray, dict, Path]:
        path = self.root / "new_joints" / f"{motion_id}.npy"
        if not path.is_file():
            raise FileNotFoundError(f"HumanML3D motion {motion_id!r} not found at {path}")
        arr = read_positions(path)
        if arr.shape[1:] != (22, 3):
            raise MotionFormatError(f"expected (frames, 22, 3) joint positions, got {arr.shape}", path)
        if arr.shape[0] == 0:
            raise MotionFormatError("the motion has zero frames", path)
        check_values(arr, "the motion", lambda m: MotionFormatError(m, path))
        try:
            pos, info = retarget_positions(arr, SMPL22.joint_names, _IDENTITY, up="y", units="m")
        except RetargetError as e:
            raise MotionFormatError(str(e), path) from None
        return pos, info, path

    def captions(self, motion_id: str) -> list[tuple[str, float, float]]:
        f = self.root / "texts" / f"{motion_id}.txt"
        return read_captions(f) if f.is_file() else []

    def _clip(self, pos, info, path, name, texts, fps, start, end, extra) -> MotionClip:
        check_resampled((pos.shape[0] - 1) / SOURCE_FPS, fps, pos.shape[1], lambda m: MotionFormatError(m, path))
        times = np.arange(pos.shape[0]) / SOURCE_FPS
        t_out = output_times(float(times[-1]), fps)
        meta = {"format": "humanml3d", "source_fps": SOURCE_FPS, "source_frames": int(pos.shape[0]),
                "source_joints": 22, "source_duration_s": float(times[-1]), "span_s": [start, end], **info, **extra}
        return MotionClip(positions=resample_linear(times, pos, t_out), fps=float(fps), name=name,
                          source=str(path), texts=texts, meta=json_safe(meta))

    def load(self, motion_id: str, fps: float = 30) -> MotionClip:
        """The whole motion with the whole-clip captions; sub-clip captions go to ``meta['subclip_captions']``."""
        pos, info, path = self._positions(motion_id)
        caps = self.captions(motion_id)
        whole = [c for c, a, b in caps if a == 0 and b == 0]
        sub = [[c, a, b] for c, a, b in caps if not (a == 0 and b == 0)]
        return self._clip(pos, info, path, motion_id, whole, fps, 0.0, 0.0, {"subclip_captions": sub})

    def load_subclips(self, motion_id: str, fps: float = 30, min_frames: int = 1) -> list[MotionClip]:
        """One clip per caption span, named ``<id>`` (whole) or ``<id>@<start>-<end>``; spans shorter than
        ``min_frames`` source frames (HumanML3D's own loader uses 40) are skipped."""
        raw, _, path = self._positions(motion_id)
        spans: dict[tuple[float, float], list[str]] = {}
        for c, a, b in self.captions(motion_id):
            spans.setdefault((a, b), []).append(c)
        clips = []
        for (a, b), texts in spans.items():
            if a == 0 and b == 0:
                seg = raw
                name = motion_id
            else:
                seg = raw[int(a * SOURCE_FPS):int(b * SOURCE_FPS)]
                name = f"{motion_id}@{a:g}-{b:g}"
            if seg.shape[0] < max(min_frames, 1):
                continue
            try:
                pos, info = retarget_positions(seg, SMPL22.joint_names, _IDENTITY, up="y", units="m")
            except RetargetError as e:
                raise MotionFormatError(str(e), path) from None
            clips.append(self._clip(pos, info, path, name, texts, fps, a, b, {}))
        return clips
