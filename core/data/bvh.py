"""BVH reader (any rig: LAFAN1, CMU conversions, Mixamo, Blender exports, SMPL-named) -> SMPL22.

Parsing: ``HIERARCHY`` with ``ROOT``/``JOINT``/``End Site`` blocks, ``OFFSET`` and ``CHANNELS`` (any subset and
order of X/Y/Z position and rotation channels, on any joint), then ``MOTION`` with ``Frames:``,
``Frame Time:`` and one line of numbers a frame. Malformed input raises :class:`MotionFormatError` naming
the line.

Forward kinematics, the usual BVH convention: a joint's local translation is its OFFSET, replaced by its
position channels where it has them (so a root's absolute positions are used as they are); its local
rotation is the product of its rotation channels in the listed order (``Zrotation Xrotation Yrotation`` ->
``Rz @ Rx @ Ry``), angles in degrees; ``G_j = G_parent R_j`` and ``p_j = p_parent + G_parent t_j``. End Sites
become points named ``<parent>_end``. Rotations are resampled by slerp (translations linearly) to the
requested fps before FK.

Rigs are recognised by joint names, ignoring case, namespaces (``mixamorig:``) and separators; pass
``joint_map={smpl_joint: bvh_joint}`` for any other rig. Units are guessed from body height (cm, m, inch)
unless ``units=`` is given; ``up='auto'`` (default) finds Y-up or Z-up from the trunk.
"""
from __future__ import annotations

import codecs
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from core.data.clip import MotionClip
from core.data.format_error import MotionFormatError
from core.data.labels import labels_for
from core.data.retarget import RetargetError, match_rig, output_times, retarget_positions
from core.data.rotations import euler_to_matrix, matrix_to_quat, quat_to_matrix, resample_linear, resample_quats
from core.io.plain_json import json_safe
from core.limits import (
    HIERARCHY_DEPTH,
    MOTION_FILE_BYTES,
    MOTION_FRAMES,
    MOTION_JOINT_FRAMES,
    MOTION_JOINTS,
    MOTION_SECONDS,
    MOTION_VALUE,
    TEXT_LINE_CHARS,
    check_declared,
    check_file_size,
    check_resampled,
)

# Files up to this size are parsed in one pass (the motion array is at most 4x the file); larger ones are
# checked in a first pass that stores nothing, so refusing them costs no more than a line at a time.
_SINGLE_PASS_BYTES = 16 << 20

# SMPL22 joint -> candidate names per rig (the first that exists wins). Missing spine/collar/head/toe
# joints are filled by the retargeter.
BVH_RIGS: dict[str, dict[str, tuple[str, ...]]] = {  # "_signature": names unique to a rig
    "smpl": {n: (n,) for n in (
        "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2", "left_ankle",
        "right_ankle", "spine3", "left_foot", "right_foot", "neck", "left_collar", "right_collar", "head",
        "left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist")},
    # Mixamo (also "mixamorig:"-prefixed), LAFAN1 (LeftToe, Spine..Spine2) and most DCC exports
    "mixamo": {
        "pelvis": ("Hips",), "spine1": ("Spine",), "spine2": ("Spine1",), "spine3": ("Spine2",),
        "neck": ("Neck",), "head": ("Head",),
        "left_hip": ("LeftUpLeg",), "left_knee": ("LeftLeg",), "left_ankle": ("LeftFoot",),
        "left_foot": ("LeftToeBase", "LeftToe"),
        "right_hip": ("RightUpLeg",), "right_knee": ("RightLeg",), "right_ankle": ("RightFoot",),
        "right_foot": ("RightToeBase", "RightToe"),
        "left_collar": ("LeftShoulder",), "left_shoulder": ("LeftArm",), "left_elbow": ("LeftForeArm",),
        "left_wrist": ("LeftHand",),
        "right_collar": ("RightShoulder",), "right_shoulder": ("RightArm",), "right_elbow": ("RightForeArm",),
        "right_wrist": ("RightHand",),
    },
    # the CMU BVH conversions: Hips, LHipJoint, LeftUpLeg..., LowerBack, Spine, Spine1, Neck, Neck1, Head
    "cmu_bvh": {
        "_signature": ("LowerBack", "LHipJoint", "RHipJoint", "Neck1"),
        "pelvis": ("Hips",), "spine1": ("LowerBack",), "spine2": ("Spine",), "spine3": ("Spine1",),
        "neck": ("Neck1",), "head": ("Head",),
        "left_hip": ("LeftUpLeg",), "left_knee": ("LeftLeg",), "left_ankle": ("LeftFoot",),
        "left_foot": ("LeftToeBase",),
        "right_hip": ("RightUpLeg",), "right_knee": ("RightLeg",), "right_ankle": ("RightFoot",),
        "right_foot": ("RightToeBase",),
        "left_shoulder": ("LeftArm",), "left_elbow": ("LeftForeArm",), "left_wrist": ("LeftHand",),
        "right_shoulder": ("RightArm",), "right_elbow": ("RightForeArm",), "right_wrist": ("RightHand",),
    },
    # generic anatomical names (Blender/Rigify-like, many hand-made rigs)
    "anatomical": {
        "pelvis": ("pelvis", "hips", "hip", "root"), "spine1": ("spine", "abdomen", "spine01"),
        "spine2": ("chest", "spine02"), "spine3": ("upperchest", "spine03"), "neck": ("neck",),
        "head": ("head",),
        "left_hip": ("lthigh", "leftthigh", "thighl", "lhip", "lefthip", "thigh.l"),
        "left_knee": ("lshin", "leftshin", "shinl", "lknee", "leftknee", "lcalf", "calfl"),
        "left_ankle": ("lfoot", "footl", "lankle", "leftankle", "foot.l"),
        "left_foot": ("ltoe", "toel", "lefttoe", "ltoes", "toe.l"),
        "right_hip": ("rthigh", "rightthigh", "thighr", "rhip", "righthip", "thigh.r"),
        "right_knee": ("rshin", "rightshin", "shinr", "rknee", "rightknee", "rcalf", "calfr"),
        "right_ankle": ("rfoot", "footr", "rankle", "rightankle", "foot.r"),
        "right_foot": ("rtoe", "toer", "righttoe", "rtoes", "toe.r"),
        "left_collar": ("lcollar", "leftcollar", "lclavicle", "shoulderl", "shoulder.l"),
        "left_shoulder": ("lshldr", "lupperarm", "leftupperarm", "upperarml", "lshoulder", "upper_arm.l"),
        "left_elbow": ("lforearm", "leftforearm", "forearml", "lelbow", "leftelbow", "forearm.l"),
        "left_wrist": ("lhand", "lefthand", "handl", "lwrist", "leftwrist", "hand.l"),
        "right_collar": ("rcollar", "rightcollar", "rclavicle", "shoulderr", "shoulder.r"),
        "right_shoulder": ("rshldr", "rupperarm", "rightupperarm", "upperarmr", "rshoulder", "upper_arm.r"),
        "right_elbow": ("rforearm", "rightforearm", "forearmr", "relbow", "rightelbow", "forearm.r"),
        "right_wrist": ("rhand", "righthand", "handr", "rwrist", "rightwrist", "hand.r"),
    },
}

_CHANNELS = {"xposition": ("p", 0), "yposition": ("p", 1), "zposition": ("p", 2),
             "xrotation": ("r", "x"), "yrotation": ("r", "y"), "zrotation": ("r", "z")}


@dataclass
class BvhJoint:
    name: str
    parent: int
    offset: np.ndarray
    channels: tuple[str, ...]  # lower-case channel names
    channel_start: int
    is_end: bool = False


@dataclass
class BvhData:
    joints: list[BvhJoint]
    frame_time: float
    motion: np.ndarray  # (frames, n_channels), as in the file (degrees, file units)

    @property
    def names(self) -> list[str]:
        return [j.name for j in self.joints]


def _encoding(path: Path) -> str:
    """UTF-8 when the whole file decodes as UTF-8 (checked block by block), else Latin-1."""
    dec = codecs.getincrementaldecoder("utf-8")()
    try:
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                dec.decode(block)
        dec.decode(b"", final=True)
    except UnicodeDecodeError:
        return "latin-1"
    except OSError as e:
        raise MotionFormatError(f"cannot read the file ({e.strerror or e})", path) from None
    return "utf-8"


def _read_line(f, path: Path, ln: int) -> str:
    """One line (universal newlines), refused past ``TEXT_LINE_CHARS`` so a file without newlines cannot
    be read as one giant line."""
    s = f.readline(TEXT_LINE_CHARS + 1)
    if len(s) > TEXT_LINE_CHARS and not s.endswith("\n"):
        raise MotionFormatError(f"the line is longer than {TEXT_LINE_CHARS:,} characters", path, ln + 1)
    return s


class _Tokens:
    """Whitespace tokens of the hierarchy with their line numbers, read lazily up to the MOTION line."""

    def __init__(self, f, path: Path):
        self.f, self.path = f, path
        self.line = 0                 # lines read so far
        self.motion_line: int | None = None
        self._pending: list[str] = []
        self._eof = False

    def _fill(self) -> bool:
        while not self._pending:
            if self._eof or self.motion_line is not None:
                return False
            s = _read_line(self.f, self.path, self.line)
            if not s:
                self._eof = True
                return False
            self.line += 1
            if s.strip().upper().startswith("MOTION"):
                self.motion_line = self.line
                return False
            self._pending = s.split()[::-1]
        return True

    def peek(self) -> tuple[str, int] | None:
        return (self._pending[-1], self.line) if self._fill() else None

    def next(self, what: str) -> tuple[str, int]:
        if not self._fill():
            if self.motion_line is None:
                raise MotionFormatError("no MOTION section", self.path, self.line)
            raise MotionFormatError(f"the hierarchy ends early: expected {what}", self.path, self.line)
        return self._pending.pop(), self.line

    def expect(self, word: str) -> int:
        t, ln = self.next(repr(word))
        if t.upper() != word.upper():
            raise MotionFormatError(f"expected {word!r}, found {t!r}", self.path, ln)
        return ln


def _open_joint(tk: _Tokens, name: str, parent: int, joints: list[BvhJoint], n_channels: int,
                is_end: bool) -> int:
    """Parse ``{ OFFSET x y z [CHANNELS n ...]`` of one joint, append it; returns the new channel count."""
    path = tk.path
    if len(joints) >= MOTION_JOINTS:
        raise MotionFormatError(f"the hierarchy has more than {MOTION_JOINTS:,} joints (the limit)", path, tk.line)
    tk.expect("{")
    tk.expect("OFFSET")
    vals = []
    for _ in range(3):
        t, ln = tk.next("an OFFSET number")
        try:
            vals.append(float(t))
        except ValueError:
            raise MotionFormatError(f"OFFSET of {name!r}: {t!r} is not a number", path, ln) from None
        if not math.isfinite(vals[-1]) or abs(vals[-1]) > MOTION_VALUE:
            raise MotionFormatError(f"OFFSET of {name!r}: {t!r} is not a finite number up to {MOTION_VALUE:g}",
                                    path, ln)
    channels: tuple[str, ...] = ()
    if not is_end:
        t, ln = tk.next("CHANNELS")
        if t.upper() != "CHANNELS":
            raise MotionFormatError(f"joint {name!r}: expected CHANNELS after OFFSET, found {t!r}", path, ln)
        t, ln = tk.next("a channel count")
        try:
            n = int(t)
        except ValueError:
            raise MotionFormatError(f"joint {name!r}: channel count {t!r} is not an integer", path, ln) from None
        if not 0 <= n <= 6:
            raise MotionFormatError(f"joint {name!r}: {n} channels (at most 6: 3 positions, 3 rotations)", path, ln)
        chans = []
        for _ in range(n):
            c, cln = tk.next("a channel name")
            if c.lower() not in _CHANNELS:
                raise MotionFormatError(f"joint {name!r}: unknown channel {c!r} (use X/Y/Z position/rotation)",
                                        path, cln)
            chans.append(c.lower())
        if len(set(chans)) != len(chans):
            raise MotionFormatError(f"joint {name!r}: a channel is listed twice", path, ln)
        channels = tuple(chans)
    joints.append(BvhJoint(name, parent, np.array(vals), channels, n_channels, is_end))
    return n_channels + len(channels)


def _parse_hierarchy(tk: _Tokens) -> tuple[list[BvhJoint], int]:
    """The joint tree, parsed with an explicit stack (no recursion: any depth up to the limit is safe)."""
    path = tk.path
    t, ln = tk.next("HIERARCHY")
    if t.upper() != "HIERARCHY":
        raise MotionFormatError(f"a BVH file starts with HIERARCHY, found {t!r}", path, ln)
    tk.expect("ROOT")
    root, _ = tk.next("the root joint's name")
    joints: list[BvhJoint] = []
    n_ch = _open_joint(tk, root, -1, joints, 0, False)
    stack = [0]                                     # the open joints, innermost last
    while stack:
        me = stack[-1]
        t, ln = tk.next("JOINT, End Site or '}'")
        up = t.upper()
        if up == "}":
            stack.pop()
            continue
        name = joints[me].name
        if joints[me].is_end:
            raise MotionFormatError(f"an End Site cannot have children (found {t!r})", path, ln)
        if up not in ("JOINT", "END"):
            raise MotionFormatError(f"expected JOINT, End Site or '}}' in joint {name!r}, found {t!r}", path, ln)
        if len(stack) >= HIERARCHY_DEPTH:
            raise MotionFormatError(f"the hierarchy is nested more than {HIERARCHY_DEPTH} joints deep (the limit)",
                                    path, ln)
        if up == "JOINT":
            child, _ = tk.next("a joint name")
            n_ch = _open_joint(tk, child, me, joints, n_ch, False)
        else:
            site, sln = tk.next("Site")
            if site.upper() != "SITE":
                raise MotionFormatError(f"expected 'End Site', found 'End {site}'", path, sln)
            n_ch = _open_joint(tk, f"{name}_end", me, joints, n_ch, True)
        stack.append(len(joints) - 1)
    extra = tk.peek()
    if extra is not None:
        raise MotionFormatError(f"unexpected {extra[0]!r} after the root joint's closing '}}' (one ROOT per file)",
                                path, extra[1])
    if tk.motion_line is None:
        tk.next("MOTION")                           # raises "no MOTION section"
    return joints, n_ch


def parse_bvh(path: str | Path) -> BvhData:
    """Parse a BVH file, streaming: the hierarchy token by token, the frames line by line.

    Declared sizes are checked against :mod:`core.limits` before the motion array is allocated; a file
    larger than ``_SINGLE_PASS_BYTES`` is checked in a first pass that stores nothing, so a refusal never
    holds much more memory than the file itself.
    """
    path = Path(path)
    size = check_file_size(path, MOTION_FILE_BYTES, "the file", lambda m: MotionFormatError(m, path))
    with open(path, encoding=_encoding(path), newline=None) as f:
        tk = _Tokens(f, path)
        joints, n_ch = _parse_hierarchy(tk)
        names = [j.name for j in joints]
        dup = {n for n in names if names.count(n) > 1} if len(set(names)) != len(names) else set()
        if dup:
            raise MotionFormatError(f"joint names used twice: {', '.join(sorted(dup))}", path)
        ln = tk.line

        def header(label: str) -> tuple[str, int]:
            nonlocal ln
            while True:
                s = _read_line(f, path, ln)
                if not s:
                    raise MotionFormatError(f"the MOTION section lacks {label!r}", path, ln)
                ln += 1
                if s.strip():
                    break
            s = s.strip()
            if not s.lower().startswith(label.lower()):
                raise MotionFormatError(f"expected {label!r}, found {s[:40]!r}", path, ln)
            return s[len(label):].strip(), ln

        val, hln = header("Frames:")
        try:
            n_frames = int(val)
        except ValueError:
            raise MotionFormatError(f"frame count {val!r} is not an integer", path, hln) from None
        if n_frames <= 0:
            raise MotionFormatError("the motion has zero frames", path, hln)
        def fail(m):
            return MotionFormatError(m, path, hln)
        check_declared(n_frames, MOTION_FRAMES, "the declared frame count", fail, "frames")
        check_declared(n_frames * len(joints), MOTION_JOINT_FRAMES,
                       f"the declared frames x joints ({n_frames:,} x {len(joints)})", fail)
        val, hln = header("Frame Time:")
        try:
            frame_time = float(val)
        except ValueError:
            raise MotionFormatError(f"frame time {val!r} is not a number", path, hln) from None
        if not (frame_time > 0 and math.isfinite(frame_time)):
            raise MotionFormatError(f"frame time must be a positive number, got {frame_time}", path, hln)
        check_declared((n_frames - 1) * frame_time, MOTION_SECONDS, "the motion's duration",
                       lambda m: MotionFormatError(m, path, hln), "s")
        data_line, data_at = ln, f.tell()
        # a value takes at least two characters (a digit and a separator): a declaration that cannot fit
        # in the file also gets the first pass, which reports how many frames there really are
        if size > _SINGLE_PASS_BYTES or 2 * n_frames * n_ch > size:
            _read_frames(f, path, data_line, n_frames, n_ch, None)     # refuse before allocating
            f.seek(data_at)
        motion = np.empty((n_frames, n_ch))
        _read_frames(f, path, data_line, n_frames, n_ch, motion)
    return BvhData(joints, frame_time, motion)


def _read_frames(f, path: Path, ln: int, n_frames: int, n_ch: int, out: np.ndarray | None) -> None:
    """Read the frame lines after line ``ln``: count and values checked; stored in ``out`` when given."""
    frame = 0
    while True:
        s = _read_line(f, path, ln)
        if not s:
            break
        ln += 1
        if not s.strip():
            continue
        if frame >= n_frames:
            raise MotionFormatError(f"more frame lines than the {n_frames} declared in 'Frames:'", path, ln)
        parts = s.split()
        if len(parts) != n_ch:
            raise MotionFormatError(f"frame {frame} has {len(parts)} values; the hierarchy declares {n_ch} channels",
                                    path, ln)
        try:
            row = [float(v) for v in parts]
        except ValueError:
            bad = next(v for v in parts if not _is_float(v))
            raise MotionFormatError(f"frame {frame}: {bad!r} is not a number", path, ln) from None
        if not all(map(math.isfinite, row)):
            raise MotionFormatError(f"the motion contains NaN or infinite values (frame {frame})", path, ln)
        if row and max(map(abs, row)) > MOTION_VALUE:
            raise MotionFormatError(f"frame {frame} holds a value of {max(map(abs, row)):.3g}; the limit is "
                                    f"{MOTION_VALUE:g}", path, ln)
        if out is not None:
            out[frame] = row
        frame += 1
    if frame < n_frames:
        raise MotionFormatError(f"'Frames:' declares {n_frames} frames but the file has {frame}", path, ln)


def _is_float(v: str) -> bool:
    try:
        float(v)
        return True
    except ValueError:
        return False


def local_transforms(bvh: BvhData) -> tuple[np.ndarray, np.ndarray]:
    """Per frame and joint: local translations ``(T, J, 3)`` and rotations ``(T, J, 3, 3)``."""
    t = bvh.motion.shape[0]
    nj = len(bvh.joints)
    trans = np.broadcast_to(np.stack([j.offset for j in bvh.joints]), (t, nj, 3)).copy()
    rots = np.broadcast_to(np.eye(3), (t, nj, 3, 3)).copy()
    for ji, j in enumerate(bvh.joints):
        rot_axes, rot_cols = "", []
        for k, c in enumerate(j.channels):
            kind, which = _CHANNELS[c]
            col = j.channel_start + k
            if kind == "p":
                trans[:, ji, which] = bvh.motion[:, col]
            else:
                rot_axes += which
                rot_cols.append(col)
        if rot_axes:
            rots[:, ji] = euler_to_matrix(bvh.motion[:, rot_cols], rot_axes, degrees=True, intrinsic=True)
    return trans, rots


def forward_kinematics(bvh: BvhData, trans: np.ndarray, rots: np.ndarray) -> np.ndarray:
    """World positions ``(T, J, 3)`` in file units and axes."""
    pos = np.zeros(trans.shape)
    glob = np.zeros(rots.shape)
    for ji, j in enumerate(bvh.joints):
        if j.parent < 0:
            pos[:, ji] = trans[:, ji]
            glob[:, ji] = rots[:, ji]
        else:
            g = glob[:, j.parent]
            pos[:, ji] = pos[:, j.parent] + np.einsum("tij,tj->ti", g, trans[:, ji])
            glob[:, ji] = g @ rots[:, ji]
    return pos


def bvh_positions(bvh: BvhData, t_out: np.ndarray | None = None) -> np.ndarray:
    """World positions at the file's frames, or at times ``t_out`` (slerped local rotations)."""
    trans, rots = local_transforms(bvh)
    if t_out is not None:
        times = np.arange(bvh.motion.shape[0]) * bvh.frame_time
        trans = resample_linear(times, trans, t_out)
        rots = quat_to_matrix(resample_quats(times, matrix_to_quat(rots), t_out))
    return forward_kinematics(bvh, trans, rots)


def load_bvh(path: str | Path, fps: float = 30, joint_map: dict[str, str] | None = None,
             units: str | float = "auto", up: str = "auto", name: str | None = None,
             first_frame: int = 0, source_fps: float | None = None) -> MotionClip:
    """A BVH file as a :class:`MotionClip` on SMPL22 at ``fps``.

    ``first_frame`` drops the frames before it (a conversion's T-pose, which would otherwise set the facing
    and the floor); ``source_fps`` overrides the header's frame time where the header is known to be wrong."""
    path = Path(path)
    bvh = parse_bvh(path)
    if first_frame < 0 or first_frame and first_frame >= bvh.motion.shape[0] - 1:
        raise MotionFormatError(f"first_frame {first_frame} leaves fewer than two of the file's "
                                f"{bvh.motion.shape[0]} frames", path)
    if source_fps is not None and not (math.isfinite(source_fps) and source_fps > 0):
        raise MotionFormatError(f"source_fps must be a positive number, got {source_fps}", path)
    if first_frame or source_fps is not None:
        bvh = BvhData(bvh.joints, 1.0 / source_fps if source_fps else bvh.frame_time, bvh.motion[first_frame:])
    names = bvh.names
    duration = (bvh.motion.shape[0] - 1) * bvh.frame_time
    check_resampled(duration, fps, len(names), lambda m: MotionFormatError(m, path))
    try:
        if joint_map is None:
            rig, joint_map = match_rig([j.name for j in bvh.joints if not j.is_end], BVH_RIGS)
        else:
            rig = "custom"
        t_out = output_times(duration, fps)
        pos = bvh_positions(bvh, t_out)
        smpl, info = retarget_positions(pos, names, joint_map, up=up, units=units)
    except RetargetError as e:
        raise MotionFormatError(str(e), path) from None
    clip_name = name or path.stem
    meta = {"format": "bvh", "rig": rig, "joint_map": joint_map, "source_fps": 1.0 / bvh.frame_time,
            "first_frame": int(first_frame),
            "source_frames": int(bvh.motion.shape[0]), "source_duration_s": duration,
            "source_joints": sum(not j.is_end for j in bvh.joints), **info}
    return MotionClip(positions=smpl, fps=float(fps), name=clip_name, source=str(path),
                      texts=labels_for(clip_name), meta=json_safe(meta))
