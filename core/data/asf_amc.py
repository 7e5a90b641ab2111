"""Acclaim ASF skeleton + AMC motion (the CMU mocap database) -> SMPL22.

Forward kinematics follows the Acclaim definition: each bone has a fixed local frame ``C`` given by its
``axis`` angles (in the axis order, about fixed axes), its motion ``M`` comes from the AMC values of its
``dof`` channels (applied in the listed order, about fixed axes), and

    G_bone = G_parent  C M C^-1,      end_bone = end_parent + G_bone (direction * length)

with the root's ``G`` built the same way from its ``orientation``/``axis`` and the RX RY RZ values, and its
position from TX TY TZ (in the root ``order``). Lengths are in ASF units: ``:units length L`` means one
unit is (1/L) inch (CMU: L = 0.45, so 1 unit = 0.0564 m); a file without it is sized by body height.
CMU is Y-up. The CMU files carry no frame rate: it is 120 fps (``source_fps``).
"""
from __future__ import annotations

import collections
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from core.data.clip import MotionClip
from core.data.format_error import MotionFormatError
from core.data.labels import labels_for
from core.data.retarget import RetargetError, estimate_height, output_times, retarget_positions
from core.data.rotations import euler_to_matrix, resample_linear
from core.io.plain_json import json_safe
from core.limits import (
    MOTION_FILE_BYTES,
    MOTION_FRAMES,
    MOTION_JOINT_FRAMES,
    MOTION_JOINTS,
    MOTION_SECONDS,
    MOTION_VALUE,
    SMALL_FILE_BYTES,
    TEXT_LINE_CHARS,
    check_declared,
    check_file_size,
    check_resampled,
)

# SMPL22 joint -> the ASF bone whose END is that joint ("root" is the root position). Spine1/2/3 are the
# ends of lowerback/upperback/thorax; the neck is the lowerneck's end (just above the shoulders, as in SMPL)
# and the head the upperneck's end. Collars are filled: CMU clavicles start at spine3 itself.
CMU_MAP = {
    "pelvis": "root",
    "left_hip": "lhipjoint", "left_knee": "lfemur", "left_ankle": "ltibia", "left_foot": "lfoot",
    "right_hip": "rhipjoint", "right_knee": "rfemur", "right_ankle": "rtibia", "right_foot": "rfoot",
    "spine1": "lowerback", "spine2": "upperback", "spine3": "thorax", "neck": "lowerneck", "head": "upperneck",
    "left_shoulder": "lclavicle", "left_elbow": "lhumerus", "left_wrist": "lradius",
    "right_shoulder": "rclavicle", "right_elbow": "rhumerus", "right_wrist": "rradius",
}

_DOF_NAMES = ("rx", "ry", "rz", "tx", "ty", "tz", "l")
_ROOT_CHANNELS = ("TX", "TY", "TZ", "RX", "RY", "RZ")


@dataclass
class AsfBone:
    name: str
    direction: np.ndarray
    length: float
    axis: np.ndarray  # degrees or radians as in the file
    axis_order: str
    dof: tuple[str, ...] = ()
    parent: str | None = None


@dataclass
class AsfSkeleton:
    bones: dict[str, AsfBone]
    order: list[str]  # bones with parents before children, "root" first
    root_order: tuple[str, ...]
    root_axis_order: str
    root_position: np.ndarray
    root_orientation: np.ndarray
    length_unit: float | None
    degrees: bool
    path: Path | None = None
    extras: dict = field(default_factory=dict)


def _floats(tokens, path, line, what, n: int | None = None):
    if n is not None:
        if len(tokens) < n:
            raise MotionFormatError(f"{what}: expected {n} number{'s' if n > 1 else ''}, got {len(tokens)}",
                                    path, line)
        tokens = tokens[:n]
    try:
        vals = np.array([float(t) for t in tokens], dtype=np.float64)
    except ValueError:
        raise MotionFormatError(f"{what}: expected numbers, got {' '.join(tokens)[:60]!r}", path, line) from None
    if not np.isfinite(vals).all() or (vals.size and np.abs(vals).max() > MOTION_VALUE):
        raise MotionFormatError(f"{what}: {' '.join(tokens)[:60]!r} is not finite up to {MOTION_VALUE:g}", path, line)
    return vals


def _axis_order(token: str, path, line, what: str) -> str:
    order = token.upper()
    if not 1 <= len(order) <= 3 or set(order) - set("XYZ") or len(set(order)) != len(order):
        raise MotionFormatError(f"{what}: axis order {token!r} is not an order of X, Y, Z (e.g. XYZ)", path, line)
    return order


def _value(tok: list[str], path, line, what: str) -> str:
    if len(tok) < 2:
        raise MotionFormatError(f"{what} has no value", path, line)
    return tok[1]


def parse_asf(path: str | Path) -> AsfSkeleton:
    path = Path(path)
    check_file_size(path, SMALL_FILE_BYTES, "the ASF skeleton", lambda m: MotionFormatError(m, path))
    lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    bones: dict[str, AsfBone] = {}
    root_order, root_axis = ("TX", "TY", "TZ", "RX", "RY", "RZ"), "XYZ"
    root_pos, root_ori = np.zeros(3), np.zeros(3)
    length_unit, degrees = None, True
    section = None
    cur: dict | None = None
    hierarchy: list[tuple[int, list[str]]] = []
    for ln, raw in enumerate(lines, start=1):
        s = raw.split("#", 1)[0].strip()
        if not s:
            continue
        tok = s.split()
        if tok[0].startswith(":"):
            section = tok[0][1:].lower()
            continue
        key = tok[0].lower()
        if section == "units":
            if key == "length" and len(tok) > 1:
                length_unit = float(_floats(tok[1:], path, ln, "units length", 1)[0])
                if not length_unit > 0:
                    raise MotionFormatError(f"units length must be positive, got {tok[1]!r}", path, ln)
            elif key == "angle" and len(tok) > 1:
                degrees = tok[1].lower().startswith("deg")
        elif section == "root":
            if key == "order":
                root_order = tuple(t.upper() for t in tok[1:])
                if set(root_order) - set(_ROOT_CHANNELS) or len(set(root_order)) != len(root_order):
                    raise MotionFormatError(f"root order {' '.join(tok[1:])!r}: use each of TX TY TZ RX RY RZ at "
                                            "most once", path, ln)
            elif key == "axis":
                root_axis = _axis_order(_value(tok, path, ln, "root axis"), path, ln, "root axis")
            elif key == "position":
                root_pos = _floats(tok[1:], path, ln, "root position", 3)
            elif key == "orientation":
                root_ori = _floats(tok[1:], path, ln, "root orientation", 3)
        elif section == "bonedata":
            if key == "begin":
                cur = {"line": ln}
            elif key == "end":
                if cur is None:
                    raise MotionFormatError("'end' without a matching 'begin' in :bonedata", path, ln)
                for need in ("name", "direction", "length", "axis"):
                    if need not in cur:
                        raise MotionFormatError(f"bone defined here lacks its {need!r}", path, cur["line"])
                if cur["name"] in bones or cur["name"] == "root":
                    raise MotionFormatError(f"bone {cur['name']!r} is defined twice", path, cur["line"])
                if len(bones) >= MOTION_JOINTS:
                    raise MotionFormatError(f"the skeleton has more than {MOTION_JOINTS:,} bones (the limit)",
                                            path, ln)
                bones[cur["name"]] = AsfBone(cur["name"], cur["direction"], cur["length"], cur["axis"],
                                             cur["axis_order"], tuple(cur.get("dof", ())))
                cur = None
            elif cur is None:
                raise MotionFormatError(f"{tok[0]!r} outside a bone's begin/end block", path, ln)
            elif key == "name":
                cur["name"] = _value(tok, path, ln, "bone name")
            elif key == "direction":
                cur["direction"] = _floats(tok[1:], path, ln, "bone direction", 3)
            elif key == "length":
                cur["length"] = float(_floats(tok[1:], path, ln, "bone length", 1)[0])
            elif key == "axis":
                if len(tok) < 5:
                    raise MotionFormatError("bone axis needs three angles and an order (e.g. 0 0 20 XYZ)", path, ln)
                cur["axis"] = _floats(tok[1:4], path, ln, "bone axis", 3)
                cur["axis_order"] = _axis_order(tok[4], path, ln, "bone axis")
            elif key == "dof":
                dof = tuple(t.lower() for t in tok[1:])
                bad = [d for d in dof if d not in _DOF_NAMES]
                if bad:
                    raise MotionFormatError(f"unknown degree of freedom {bad[0]!r}", path, ln)
                if len(set(dof)) != len(dof):
                    raise MotionFormatError("a degree of freedom is listed twice", path, ln)
                cur["dof"] = dof
        elif section == "hierarchy":
            if key in ("begin", "end"):
                continue
            hierarchy.append((ln, tok))
    if not bones:
        raise MotionFormatError("no bones found in :bonedata", path)
    children: dict[str, list[str]] = {}
    for ln, tok in hierarchy:
        parent = tok[0]
        if parent != "root" and parent not in bones:
            raise MotionFormatError(f"hierarchy names an unknown bone {parent!r}", path, ln)
        for c in tok[1:]:
            if c not in bones:
                raise MotionFormatError(f"hierarchy names an unknown bone {c!r}", path, ln)
            if bones[c].parent is not None:
                raise MotionFormatError(f"bone {c!r} has two parents in the hierarchy", path, ln)
            bones[c].parent = parent
            children.setdefault(parent, []).append(c)
    order, queue = [], collections.deque(["root"])
    while queue:
        b = queue.popleft()
        order.append(b)
        queue.extend(children.get(b, []))
    orphans = [b for b in bones if b not in set(order)]
    if orphans:
        raise MotionFormatError(f"bones not connected to the root in :hierarchy: {', '.join(orphans[:10])}", path)
    return AsfSkeleton(bones, order, root_order, root_axis, root_pos, root_ori, length_unit, degrees, path)


def _scan_amc(f, path: Path, skel: AsfSkeleton, columns: dict[str, int], width: int,
              out: np.ndarray | None) -> list[int]:
    """Read the AMC frames: checked line by line; values stored in ``out[frame, columns[bone]:]`` when
    given. Returns the frame numbers."""
    ndof = {b: len(skel.bones[b].dof) for b in skel.bones}
    ndof["root"] = len(skel.root_order)
    frames: list[int] = []
    seen: set[str] = set()
    frame_line = ln = 0

    def close_frame():
        missing = [b for b in ndof if ndof[b] and b not in seen]
        if missing:
            raise MotionFormatError(f"frame {frames[-1]} lacks values for {', '.join(missing[:5])}", path, frame_line)

    while True:
        raw = f.readline(TEXT_LINE_CHARS + 1)
        if not raw:
            break
        ln += 1
        if len(raw) > TEXT_LINE_CHARS and not raw.endswith("\n"):
            raise MotionFormatError(f"the line is longer than {TEXT_LINE_CHARS:,} characters", path, ln)
        s = raw.strip()
        if not s or s.startswith("#") or s.startswith(":"):
            continue
        tok = s.split()
        if len(tok) == 1 and tok[0].isascii() and tok[0].isdigit():
            if frames:
                close_frame()
            number = int(tok[0])
            if number >= 2 ** 53:
                raise MotionFormatError(f"frame number {tok[0][:30]} is too large", path, ln)
            if frames and number <= frames[-1]:
                raise MotionFormatError(f"frame number {number} follows frame {frames[-1]}: frame numbers must "
                                        "increase", path, ln)
            if len(frames) >= MOTION_FRAMES:
                raise MotionFormatError(f"the motion has more than {MOTION_FRAMES:,} frames (the limit)", path, ln)
            frames.append(number)
            frame_line = ln
            seen = set()
            continue
        if not frames:
            raise MotionFormatError(f"motion values before the first frame number: {s[:40]!r}", path, ln)
        bone = tok[0]
        if bone not in ndof:
            raise MotionFormatError(f"unknown bone {bone[:40]!r} (not in the ASF skeleton)", path, ln)
        if len(tok) - 1 != ndof[bone]:
            raise MotionFormatError(f"bone {bone!r} has {len(tok) - 1} values, its dof needs {ndof[bone]}",
                                    path, ln)
        if bone in seen:
            raise MotionFormatError(f"bone {bone!r} is given twice in frame {frames[-1]}", path, ln)
        try:
            row = [float(v) for v in tok[1:]]
        except ValueError:
            raise MotionFormatError(f"non-numeric value for bone {bone!r}: {' '.join(tok[1:])[:60]!r}", path, ln) \
                from None
        if not all(map(math.isfinite, row)):
            raise MotionFormatError(f"bone {bone!r} has NaN or infinite values", path, ln)
        if row and max(map(abs, row)) > MOTION_VALUE:
            raise MotionFormatError(f"bone {bone!r} has a value of {max(map(abs, row)):.3g}; the limit is "
                                    f"{MOTION_VALUE:g}", path, ln)
        if out is not None and row:
            c = columns[bone]
            out[len(frames) - 1, c:c + len(row)] = row
        seen.add(bone)
    if not frames:
        raise MotionFormatError("the motion has no frames", path)
    close_frame()
    return frames


def parse_amc(path: str | Path, skel: AsfSkeleton) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Frame numbers ``(T,)`` and, per bone (and "root"), its values ``(T, n_dof)`` in file units.

    A first pass checks every line and counts the frames without storing anything; the second stores the
    values in one preallocated array, so a refusal costs a line's memory and a load about the values."""
    path = Path(path)
    check_file_size(path, MOTION_FILE_BYTES, "the AMC motion", lambda m: MotionFormatError(m, path))
    ndof = {b: len(skel.bones[b].dof) for b in skel.bones}
    ndof["root"] = len(skel.root_order)
    columns, width = {}, 0
    for b, n in ndof.items():
        columns[b] = width
        width += n
    try:
        with open(path, encoding="utf-8", errors="replace") as f:
            frames = _scan_amc(f, path, skel, columns, width, None)
            check_declared(len(frames) * (len(skel.bones) + 1), MOTION_JOINT_FRAMES,
                           f"the motion's frames x bones ({len(frames):,} x {len(skel.bones) + 1})",
                           lambda m: MotionFormatError(m, path))
            out = np.zeros((len(frames), width))
            f.seek(0)
            _scan_amc(f, path, skel, columns, width, out)
    except OSError as e:
        raise MotionFormatError(f"cannot read the file ({e.strerror or e})", path) from None
    values = {b: out[:, columns[b]:columns[b] + n] for b, n in ndof.items()}
    return np.asarray(frames, dtype=np.int64), values


def forward_kinematics(skel: AsfSkeleton, values: dict[str, np.ndarray]) -> tuple[list[str], np.ndarray]:
    """World positions ``(T, 1 + n_bones, 3)`` of the root and every bone's end, in ASF units."""
    t = values["root"].shape[0]
    ang = np.deg2rad if skel.degrees else (lambda a: a)
    pos: dict[str, np.ndarray] = {}
    glob: dict[str, np.ndarray] = {}
    rv = values["root"]
    order = list(skel.root_order)
    tr = np.zeros((t, 3))
    for k, ax in enumerate("XYZ"):
        if f"T{ax}" in order:
            tr[:, k] = rv[:, order.index(f"T{ax}")]
    rot_ch = [c for c in order if c.startswith("R")]
    c_root = euler_to_matrix(ang(skel.root_orientation), skel.root_axis_order, intrinsic=False)
    m_root = euler_to_matrix(ang(rv[:, [order.index(c) for c in rot_ch]]), "".join(c[1] for c in rot_ch),
                             intrinsic=False)
    glob["root"] = c_root @ m_root @ c_root.T
    pos["root"] = tr + skel.root_position
    for name in skel.order[1:]:
        b = skel.bones[name]
        c = euler_to_matrix(ang(b.axis), b.axis_order, intrinsic=False)
        rots = [d for d in b.dof if d.startswith("r")]
        if rots:
            v = values[name][:, [b.dof.index(d) for d in rots]]
            m = euler_to_matrix(ang(v), "".join(d[1] for d in rots), intrinsic=False)
        else:
            m = np.broadcast_to(np.eye(3), (t, 3, 3))
        g = glob[b.parent] @ (c @ m @ c.T)
        glob[name] = g
        length = b.length
        if "l" in b.dof:  # a translated length channel stretches the bone
            length = length + values[name][:, b.dof.index("l")][:, None]
        pos[name] = pos[b.parent] + np.einsum("tij,j->ti", g, b.direction) * length
    names = skel.order
    return names, np.stack([pos[n] for n in names], axis=1)


def load_asf_amc(asf: str | Path | None, amc: str | Path, fps: float = 30, source_fps: float = 120,
                 units: str | float | None = None, name: str | None = None) -> MotionClip:
    """An ASF/AMC pair as a :class:`MotionClip` on SMPL22 at ``fps``.

    ``asf=None`` takes the ``.asf`` with the AMC's stem, or the only ``.asf`` beside it. ``units`` overrides
    the ASF's length unit ('m', 'cm', 'inch', 'auto' or metres per unit).
    """
    amc = Path(amc)
    if isinstance(source_fps, bool) or not isinstance(source_fps, (int, float)) or \
            not (math.isfinite(source_fps) and source_fps > 0):
        raise MotionFormatError(f"source_fps must be a positive number, not {source_fps!r}", amc)
    if asf is None:
        same = amc.with_suffix(".asf")
        found = [same] if same.is_file() else sorted(amc.parent.glob("*.asf"))
        if len(found) != 1:
            raise MotionFormatError("cannot tell which .asf skeleton goes with this motion; pass asf=", amc)
        asf = found[0]
    skel = parse_asf(asf)
    frame_ids, values = parse_amc(amc, skel)
    duration = float(frame_ids[-1] - frame_ids[0]) / float(source_fps)
    def fail(m):
        return MotionFormatError(m, amc)
    check_declared(duration, MOTION_SECONDS, f"the motion's duration at {source_fps:g} fps", fail, "s")
    check_resampled(duration, fps, len(CMU_MAP), fail)
    names, pos = forward_kinematics(skel, values)
    missing = [f"{k}->{v}" for k, v in CMU_MAP.items() if v not in names]
    if missing:
        raise MotionFormatError(f"this ASF skeleton lacks the CMU bones {', '.join(missing)}", asf)
    if units is None:
        units = 0.0254 / skel.length_unit if skel.length_unit else "auto"
    try:
        smpl, info = retarget_positions(pos, names, CMU_MAP, up="y", units=units)
    except RetargetError as e:
        raise MotionFormatError(str(e), amc) from None
    height = estimate_height(smpl)
    if not 0.9 <= height <= 2.6:
        # the ASF length unit is trusted only when it gives a human-sized body
        raise MotionFormatError(f"with length unit {skel.length_unit} the body would be {height:.2f} m tall; "
                                "pass units= ('m', 'cm', 'inch', 'auto' or metres per unit)", asf)
    times = (frame_ids - frame_ids[0]) / float(source_fps)
    t_out = output_times(float(times[-1]), fps)
    smpl = resample_linear(times, smpl, t_out)
    clip_name = name or amc.stem
    texts = labels_for(clip_name)
    meta = {"format": "asf_amc", "asf": str(asf), "source_fps": float(source_fps), "source_frames": int(len(frame_ids)),
            "source_joints": len(names), "source_duration_s": float(times[-1]),
            "asf_length_unit": skel.length_unit, "angles": "deg" if skel.degrees else "rad", **info}
    return MotionClip(positions=smpl, fps=float(fps), name=clip_name, source=str(amc), texts=texts,
                      meta=json_safe(meta))
