"""CMU's salsa couples (subjects 60, the lead, and 61, the follow; ``../shared/data/motion/cmu_salsa``) on SMPL22.

Three facts about these BVH files, each measured (``scripts/check_motion_sources.py`` prints them again):

- the conversion put a T-pose in front of every take (the wrists 0.85 m apart at frame 0, 0.03-0.55 m after);
  it is dropped before retargeting, since the loader's facing and floor would otherwise be taken from it;
- the ``_scaled`` files all stand :data:`HEIGHT_AS_READ_M` tall in metres (leg 0.642 m), lead and follow alike
  (one skeleton for both), so they are scaled by :data:`SCALE` to SMPL's 1.7 m;
- the headers say 120 fps, but the capture plays at :data:`SOURCE_FPS`: a salsa basic sways the pelvis forward
  and back once in eight beats; read at 120 fps the takes sway at 0.69 Hz (a salsa at 332 BPM, 3 of 26 takes
  within salsa's 160-220 BPM) with the feet at 5.0 m/s (99th percentile), read at 60 fps at 0.37 Hz (178 BPM,
  18 of 26 within) with the feet at 3.1 m/s, the ballroom dances' and CMU 01's pace (3.0 / 2.9 m/s); either way
  the feet swing four times a sway, as a basic's breaks and closes do.

There is no music with these dances: they are motion (in-betweening, a dance prior), not music-dance pairs.
"""
from __future__ import annotations

import re
from pathlib import Path

from core.data.bvh import load_bvh
from core.data.clip import MotionClip
from core.data.format_error import MotionFormatError

HEIGHT_AS_READ_M = 1.366     # estimate_height of every file after the T-pose is dropped (1.364-1.367)
SCALE = 1.7 / HEIGHT_AS_READ_M
SOURCE_FPS = 60.0
TPOSE_FRAMES = 1
NAME_RE = re.compile(r"^(6[01])_(\d\d)(?:_scaled)?$")
ROLES = {"60": "lead", "61": "follow"}


def salsa_take(path: str | Path) -> tuple[str, str]:
    """``(dance number, role)`` of a salsa file named ``60_NN[_scaled].bvh`` / ``61_NN[_scaled].bvh``: the two
    partners of dance NN share its number."""
    m = NAME_RE.match(Path(path).stem)
    if not m:
        raise MotionFormatError("not a CMU salsa take: expected a name like 60_01_scaled.bvh or 61_01.bvh", path)
    return m.group(2), ROLES[m.group(1)]


def load_cmu_salsa(path: str | Path, fps: float = 30, source_fps: float = SOURCE_FPS,
                   scale: float = SCALE) -> MotionClip:
    """A salsa take at ``fps`` on SMPL22: T-pose dropped, scaled to a 1.7 m body, played at ``source_fps``."""
    dance, role = salsa_take(path)
    clip = load_bvh(path, fps=fps, units=scale, up="y", first_frame=TPOSE_FRAMES, source_fps=source_fps)
    clip.meta.update({"salsa_dance": dance, "role": role, "header_fps_ignored": True})
    clip.texts = [f"salsa, the {role}", "a salsa"]
    return clip


def salsa_files(folder: str | Path) -> list[Path]:
    """The salsa takes in ``folder``, sorted (lead and follow of each dance side by side in the listing)."""
    files = sorted(p for p in Path(folder).glob("*.bvh") if NAME_RE.match(p.stem))
    if not files:
        raise FileNotFoundError(f"no CMU salsa takes (60_NN / 61_NN .bvh) in {folder}")
    return files
