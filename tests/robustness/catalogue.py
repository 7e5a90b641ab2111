"""The catalogue of named bad inputs (issue 12): every case builds one bad file (or request), loads it, and
must be refused with the format's error type and a message that names the file and the problem.

``docs/bad_inputs.md`` is rendered from these cases and the messages they really produce; the tests check
that it is up to date. Regenerate it with ``python tests/robustness/catalogue.py``.
"""
from __future__ import annotations

import argparse
import io
import json
import pickle
import struct
import sys
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

if __package__ in (None, ""):
    sys.path[:0] = [str(Path(__file__).resolve().parent), str(Path(__file__).resolve().parents[2])]

import fuzzing as F  # noqa: E402

DOC = Path(__file__).resolve().parents[2] / "docs" / "bad_inputs.md"


@dataclass(frozen=True)
class Case:
    name: str
    format: str
    input: str                  # what is wrong with the input, in words (the table's "input" column)
    error: str                  # the exception class name that must be raised
    pattern: str                # a regular expression the message must match (it names the problem)
    build: Callable             # build(folder) -> (call, name the message must contain, or None)


CASES: list[Case] = []


def case(name: str, fmt: str, what: str, error: str, pattern: str):
    def register(fn):
        CASES.append(Case(name, fmt, what, error, pattern, fn))
        return fn
    return register


# --- helpers ---------------------------------------------------------------------------------------------
def _bvh_text(joints: str, channels: int, frames: list[str], header: str | None = None) -> str:
    head = header if header is not None else f"Frames: {len(frames)}\nFrame Time: 0.0333333"
    return f"HIERARCHY\n{joints}\nMOTION\n{head}\n" + "\n".join(frames) + "\n"


_ROOT2 = ("ROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
          " JOINT Spine\n {\n  OFFSET 0 10 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n"
          "  End Site\n  {\n   OFFSET 0 10 0\n  }\n }\n}")


def _write(folder: Path, name: str, data) -> Path:
    p = folder / name
    p.parent.mkdir(parents=True, exist_ok=True)
    if isinstance(data, str):
        p.write_text(data)
    else:
        p.write_bytes(data)
    return p


def _sparse(folder: Path, name: str, size: int, head: bytes = b"") -> Path:
    """A file of ``size`` bytes that takes no disk space (a hole after ``head``)."""
    p = folder / name
    with open(p, "wb") as f:
        f.write(head)
        f.truncate(size)
    return p


def _load_motion(p, **kw):
    from core.data.loaders import load_motion
    return lambda: load_motion(p, **kw)


def _npy(shape, dtype="<f4", body: bytes | None = None) -> bytes:
    head = F.npy_header(shape, dtype)
    if body is None:
        body = b"\0" * (int(np.prod(shape)) * np.dtype(dtype).itemsize)
    return head + body


def _project(folder: Path, name: str, **changes) -> Path:
    from core.project import save_project
    p = F.tiny_project()
    for k, v in changes.items():
        setattr(p, k, v)
    return save_project(p, folder / name, backup=False)


def _rezip_project(folder: Path, name: str, edit) -> Path:
    """A valid project whose project.json (a dict) is changed by ``edit(doc)``."""
    seed = _project(folder, "seed_" + name)
    with zipfile.ZipFile(seed) as z:
        doc, arrays = json.loads(z.read("project.json")), z.read("arrays.npz")
    edit(doc)
    return _write(folder, name, F.project_with_arrays(json.dumps(doc).encode(), arrays))


def _load_project(p):
    from core.project import load_project
    return lambda: load_project(p)


def _cli(*argv: str):
    from core.cli import _check_sample_args, build_parser
    args = build_parser().parse_args(["sample", *argv])
    return lambda: _check_sample_args(args)


# --- BVH -------------------------------------------------------------------------------------------------
@case("bvh_nested_3000_deep", "BVH", "a hierarchy nested 3000 joints deep", "MotionFormatError",
      r"nested more than 256 joints deep")
def _(folder):
    depth = 3000
    body = "ROOT J0\n{\n OFFSET 0 0 0\n CHANNELS 3 Zrotation Xrotation Yrotation\n"
    body += "".join(f"JOINT J{i}\n{{\n OFFSET 0 1 0\n CHANNELS 3 Zrotation Xrotation Yrotation\n" for i in range(1, depth))
    body += "}\n" * depth
    p = _write(folder, "deep.bvh", _bvh_text(body, 3 * depth, ["0 " * 3 * depth]))
    return _load_motion(p), "deep.bvh"


@case("bvh_too_many_joints", "BVH", "1,200 joints under one root", "MotionFormatError",
      r"more than 1,000 joints \(the limit\)")
def _(folder):
    kids = "".join(f" JOINT J{i}\n {{\n  OFFSET 0 1 0\n  CHANNELS 0\n }}\n" for i in range(1200))
    body = f"ROOT R\n{{\n OFFSET 0 0 0\n CHANNELS 3 Xposition Yposition Zposition\n{kids}}}"
    p = _write(folder, "wide.bvh", _bvh_text(body, 3, ["0 0 0"]))
    return _load_motion(p), "wide.bvh"


@case("bvh_frames_declared_huge", "BVH", "'Frames: 1000000000000' over one frame line", "MotionFormatError",
      r"declared frame count is 1,000,000,000,000 frames; the limit is 1,000,000 frames")
def _(folder):
    p = _write(folder, "frames.bvh", _bvh_text(_ROOT2, 9, ["0 " * 9], "Frames: 1000000000000\nFrame Time: 0.03"))
    return _load_motion(p), "frames.bvh"


@case("bvh_fewer_frames_than_declared", "BVH", "'Frames: 10' over 3 frame lines", "MotionFormatError",
      r"'Frames:' declares 10 frames but the file has 3")
def _(folder):
    p = _write(folder, "short.bvh", _bvh_text(_ROOT2, 9, ["0 " * 9] * 3, "Frames: 10\nFrame Time: 0.03"))
    return _load_motion(p), "short.bvh"


@case("bvh_nan_value", "BVH", "a frame value 'nan'", "MotionFormatError",
      r"NaN or infinite values \(frame 1\)")
def _(folder):
    p = _write(folder, "nan.bvh", _bvh_text(_ROOT2, 9, ["0 " * 9, "0 " * 8 + "nan"]))
    return _load_motion(p), "nan.bvh"


@case("bvh_value_1e308", "BVH", "a frame value of 1e308 (its square overflows)", "MotionFormatError",
      r"frame 0 holds a value of 1e\+308; the limit is 1e\+09")
def _(folder):
    return _load_motion(_write(folder, "big.bvh", _bvh_text(_ROOT2, 9, ["0 " * 8 + "1e308"]))), "big.bvh"


@case("bvh_infinite_offset", "BVH", "an OFFSET of 'inf'", "MotionFormatError", r"OFFSET of 'Spine': 'inf' is not a finite")
def _(folder):
    p = _write(folder, "inf.bvh", _bvh_text(_ROOT2.replace("OFFSET 0 10 0", "OFFSET 0 inf 0", 1), 9, ["0 " * 9]))
    return _load_motion(p), "inf.bvh"


@case("bvh_frame_time_zero", "BVH", "'Frame Time: 0'", "MotionFormatError", r"frame time must be a positive number")
def _(folder):
    p = _write(folder, "time0.bvh", _bvh_text(_ROOT2, 9, ["0 " * 9], "Frames: 1\nFrame Time: 0"))
    return _load_motion(p), "time0.bvh"


@case("bvh_duration_huge", "BVH", "three frames a million seconds apart", "MotionFormatError",
      r"duration is 2,000,000 s; the limit is 3,600 s")
def _(folder):
    p = _write(folder, "slow.bvh", _bvh_text(_ROOT2, 9, ["0 " * 9] * 3, "Frames: 3\nFrame Time: 1000000"))
    return _load_motion(p), "slow.bvh"


@case("bvh_no_motion_section", "BVH", "a hierarchy and no MOTION section", "MotionFormatError", r"no MOTION section")
def _(folder):
    return _load_motion(_write(folder, "nomotion.bvh", f"HIERARCHY\n{_ROOT2}\n")), "nomotion.bvh"


@case("bvh_wrong_value_count", "BVH", "a frame of 5 values for 9 channels", "MotionFormatError",
      r"frame 0 has 5 values; the hierarchy declares 9 channels")
def _(folder):
    return _load_motion(_write(folder, "count.bvh", _bvh_text(_ROOT2, 9, ["0 " * 5]))), "count.bvh"


@case("bvh_not_a_number", "BVH", "a frame value '9x5'", "MotionFormatError", r"frame 0: '9x5' is not a number")
def _(folder):
    return _load_motion(_write(folder, "word.bvh", _bvh_text(_ROOT2, 9, ["0 " * 8 + "9x5"]))), "word.bvh"


@case("bvh_unknown_channel", "BVH", "a channel named 'Wrotation'", "MotionFormatError", r"unknown channel 'Wrotation'")
def _(folder):
    p = _write(folder, "chan.bvh", _bvh_text(_ROOT2.replace("Yrotation\n JOINT", "Wrotation\n JOINT"), 9, ["0 " * 9]))
    return _load_motion(p), "chan.bvh"


@case("bvh_seven_channels", "BVH", "'CHANNELS 7'", "MotionFormatError", r"7 channels \(at most 6")
def _(folder):
    p = _write(folder, "seven.bvh", _bvh_text(_ROOT2.replace("CHANNELS 6", "CHANNELS 7"), 9, ["0 " * 9]))
    return _load_motion(p), "seven.bvh"


@case("bvh_duplicate_joint_names", "BVH", "two joints named 'Spine'", "MotionFormatError",
      r"joint names used twice: Spine")
def _(folder):
    p = _write(folder, "twice.bvh", _bvh_text(_ROOT2.replace("JOINT Spine", "JOINT Spine").replace(
        "End Site\n  {\n   OFFSET 0 10 0\n  }", "JOINT Spine\n  {\n   OFFSET 0 1 0\n   CHANNELS 0\n  }"), 9, ["0 " * 9]))
    return _load_motion(p), "twice.bvh"


@case("bvh_line_without_end", "BVH", "a 2 MB line without a newline", "MotionFormatError",
      r"line is longer than 1,048,576 characters")
def _(folder):
    return _load_motion(_write(folder, "oneline.bvh", "HIERARCHY " + "x" * (2 << 20))), "oneline.bvh"


@case("bvh_file_too_large", "BVH", "a 600 MB file", "MotionFormatError", r"the file is 600.0 MiB; the limit is 512.0 MiB")
def _(folder):
    return _load_motion(_sparse(folder, "huge.bvh", 600 << 20, b"HIERARCHY\n")), "huge.bvh"


@case("bvh_resampled_too_large", "BVH", "a valid clip asked for at 10^6 fps", "MotionFormatError",
      r"resampled to 1e\+06 fps, the motion's frames x joints")
def _(folder):
    p = _write(folder, "fast.bvh", _bvh_text(_ROOT2, 9, ["0 " * 9] * 100))
    return _load_motion(p, fps=1e6), "fast.bvh"


# --- ASF / AMC -------------------------------------------------------------------------------------------
def _asf_amc(folder, name, asf_edit=None, amc_text=None):
    asf = _write(folder, f"{name}.asf", asf_edit(F.asf_text()) if asf_edit else F.asf_text())
    amc = _write(folder, f"{name}.amc", amc_text if amc_text is not None else F.amc_text())
    from core.data.asf_amc import load_asf_amc
    return lambda: load_asf_amc(asf, amc)


@case("asf_zero_length_unit", "ASF/AMC", "':units length 0'", "MotionFormatError", r"units length must be positive")
def _(folder):
    return _asf_amc(folder, "unit0", lambda t: t.replace("length 0.45", "length 0")), "unit0.asf"


@case("asf_short_direction", "ASF/AMC", "a bone direction of two numbers", "MotionFormatError",
      r"bone direction: expected 3 numbers, got 2")
def _(folder):
    def edit(t):
        i = t.index("direction ")
        j = t.index("\n", i)
        return t[:i] + "direction 1 0" + t[j:]
    return _asf_amc(folder, "dir2", edit), "dir2.asf"


@case("asf_bad_axis_order", "ASF/AMC", "a bone axis order 'XQZ'", "MotionFormatError",
      r"axis order 'XQZ' is not an order of X, Y, Z")
def _(folder):
    return _asf_amc(folder, "axis", lambda t: t.replace("axis 0 0 0 XYZ", "axis 0 0 0 XQZ", 1)), "axis.asf"


@case("asf_unknown_bone_in_hierarchy", "ASF/AMC", "a hierarchy naming a bone that is not defined", "MotionFormatError",
      r"hierarchy names an unknown bone 'tail'")
def _(folder):
    return _asf_amc(folder, "tail", lambda t: t.replace("upperneck head", "upperneck head tail")), "tail.asf"


@case("asf_bone_defined_twice", "ASF/AMC", "two bones named 'head'", "MotionFormatError", r"bone 'head' is defined twice")
def _(folder):
    return _asf_amc(folder, "twice", lambda t: t.replace("name lthumb", "name head")), "twice.asf"


@case("amc_frames_backwards", "ASF/AMC", "frame 2 followed by frame 1", "MotionFormatError",
      r"frame number 1 follows frame 2: frame numbers must increase")
def _(folder):
    text = F.amc_text(2).replace("\n1\n", "\nX\n").replace("\n2\n", "\n1\n").replace("\nX\n", "\n2\n")
    return _asf_amc(folder, "back", amc_text=text), "back.amc"


@case("amc_bone_twice_in_a_frame", "ASF/AMC", "a bone's values twice in one frame", "MotionFormatError",
      r"bone 'head' is given twice in frame 1")
def _(folder):
    text = F.amc_text(1) + "head 0 0 0\n"
    return _asf_amc(folder, "dup", amc_text=text), "dup.amc"


@case("amc_missing_bone", "ASF/AMC", "a frame without the root's values", "MotionFormatError",
      r"frame 1 lacks values for root")
def _(folder):
    text = "\n".join(ln for ln in F.amc_text(1).splitlines() if not ln.startswith("root")) + "\n"
    return _asf_amc(folder, "miss", amc_text=text), "miss.amc"


@case("amc_duration_huge", "ASF/AMC", "frames numbered 1 and 1,000,000,000", "MotionFormatError",
      r"duration at 120 fps is 8\.33333e\+06 s; the limit is 3,600 s")
def _(folder):
    text = F.amc_text(2).replace("\n2\n", "\n1000000001\n")
    return _asf_amc(folder, "gap", amc_text=text), "gap.amc"


@case("amc_nan_value", "ASF/AMC", "a bone value 'nan'", "MotionFormatError", r"bone 'head' has NaN or infinite values")
def _(folder):
    text = F.amc_text(1).replace("head 0.50 0 0", "head nan 0 0")
    return _asf_amc(folder, "nan", amc_text=text), "nan.amc"


# --- DeepMimic -------------------------------------------------------------------------------------------
def _deepmimic(folder, name, doc_or_text):
    text = doc_or_text if isinstance(doc_or_text, str) else json.dumps(doc_or_text)
    return _load_motion(_write(folder, name, text)), name


@case("deepmimic_nested_json", "DeepMimic", "'Frames' nested 100,000 lists deep", "MotionFormatError",
      r"its JSON is nested too deeply")
def _(folder):
    return _deepmimic(folder, "deep.txt", '{"Frames": ' + "[" * 100000 + "]" * 100000 + "}")


@case("deepmimic_short_frame", "DeepMimic", "a frame of 43 numbers", "MotionFormatError",
      r"frame 0 has 43 values; a DeepMimic humanoid frame has 44")
def _(folder):
    d = F.deepmimic_doc()
    d["Frames"][0] = d["Frames"][0][:43]
    return _deepmimic(folder, "short.txt", d)


@case("deepmimic_text_value", "DeepMimic", "a frame value \"x\"", "MotionFormatError", r"frame 0, value 5 is 'x', not a number")
def _(folder):
    d = F.deepmimic_doc()
    d["Frames"][0][5] = "x"
    return _deepmimic(folder, "text.txt", d)


@case("deepmimic_negative_dt", "DeepMimic", "a frame duration dt of -1", "MotionFormatError", r"frame 1 has a negative duration")
def _(folder):
    d = F.deepmimic_doc()
    d["Frames"][1][0] = -1
    return _deepmimic(folder, "neg.txt", d)


@case("deepmimic_huge_integer", "DeepMimic", "a 400-digit integer", "MotionFormatError",
      r"an integer too large for a number")
def _(folder):
    text = json.dumps(F.deepmimic_doc()).replace("0.85", "9" * 400, 1)
    return _deepmimic(folder, "bigint.txt", text)


@case("deepmimic_nan", "DeepMimic", "a NaN literal", "MotionFormatError", r"frame 0 contains NaN or infinite values")
def _(folder):
    return _deepmimic(folder, "nan.txt", json.dumps(F.deepmimic_doc()).replace("0.85", "NaN", 1))


@case("deepmimic_value_1e308", "DeepMimic", "a quaternion component of 1e308", "MotionFormatError",
      r"the clip holds a value of 1e\+308; the limit is 1e\+09")
def _(folder):
    d = F.deepmimic_doc()
    d["Frames"][0][9] = 1e308
    return _deepmimic(folder, "huge_value.txt", d)


@case("deepmimic_duration_huge", "DeepMimic", "frame durations adding up to two million seconds", "MotionFormatError",
      r"duration \(the sum of its dt\) is 2,000,000 s; the limit is 3,600 s")
def _(folder):
    d = F.deepmimic_doc()
    for fr in d["Frames"]:
        fr[0] = 1e6
    return _deepmimic(folder, "long.txt", d)


@case("deepmimic_file_too_large", "DeepMimic", "a 30 MB clip", "MotionFormatError", r"the clip is 30.0 MiB; the limit is 16.0 MiB")
def _(folder):
    from core.data.deepmimic import load_deepmimic
    p = _sparse(folder, "huge.txt", 30 << 20, b'{"Frames": [')
    return (lambda: load_deepmimic(p)), "huge.txt"


# --- joint-position .npy ---------------------------------------------------------------------------------
def _positions(folder, name, data, **kw):
    from core.data.positions_npy import load_positions_npy
    p = _write(folder, name, data)
    return (lambda: load_positions_npy(p, source_fps=30, **kw)), name


@case("npy_declares_huge_array", "joint-position .npy", "a header declaring (10^9, 22, 3) float64 over 80 bytes",
      "MotionFormatError", r"declares shape \(1000000000, 22, 3\) of float64 \(491\.7 GiB\); the limit is 1\.0 GiB")
def _(folder):
    return _positions(folder, "huge.npy", F.npy_header((10 ** 9, 22, 3), "<f8") + b"\0" * 80)


@case("npy_object_array", "joint-position .npy", "a pickled object array", "MotionFormatError", r"holds object, not numbers")
def _(folder):
    buf = io.BytesIO()
    np.save(buf, np.array([{"a": 1}], dtype=object), allow_pickle=True)
    return _positions(folder, "obj.npy", buf.getvalue())


@case("npy_truncated", "joint-position .npy", "a header declaring 100 frames over 4 frames of data", "MotionFormatError",
      r"damaged or truncated: its header declares \(100, 22, 3\)")
def _(folder):
    return _positions(folder, "cut.npy", F.npy_header((100, 22, 3)) + b"\0" * (4 * 22 * 3 * 4))


@case("npy_wrong_shape", "joint-position .npy", "an array of shape (5, 66)", "MotionFormatError",
      r"expected joint positions \(frames, joints, 3\), got shape \(5, 66\)")
def _(folder):
    return _positions(folder, "flat.npy", _npy((5, 66)))


@case("npy_too_many_joints", "joint-position .npy", "2,000 joints", "MotionFormatError",
      r"joint count is 2,000 joints; the limit is 1,000 joints")
def _(folder):
    return _positions(folder, "joints.npy", _npy((2, 2000, 3)))


@case("npy_nan", "joint-position .npy", "a NaN position", "MotionFormatError", r"the motion contains NaN or infinite values")
def _(folder):
    a = F.tiny_motion(3)
    a[1, 2, 0] = np.nan
    buf = io.BytesIO()
    np.save(buf, a)
    return _positions(folder, "nan.npy", buf.getvalue())


@case("npy_header_too_long", "joint-position .npy", "a 20 kB .npy header", "MotionFormatError",
      r"its header is damaged: Header info length \(\d+\) is large")
def _(folder):
    d = "{'descr': '<f4', 'fortran_order': False, 'shape': (1, 22, 3), " + " " * 20000 + "}\n"
    head = b"\x93NUMPY\x02\x00" + struct.pack("<I", len(d)) + d.encode()
    return _positions(folder, "longhead.npy", head + b"\0" * 264)


@case("npy_joint_names_mismatch", "joint-position .npy", "a joint_names.json of 3 names for 22 joints",
      "MotionFormatError", r"joint_names\.json lists 3 joints but the array has 22")
def _(folder):
    sub = folder / "named"
    sub.mkdir()
    (sub / "joint_names.json").write_text(json.dumps(["a", "b", "c"]))
    buf = io.BytesIO()
    np.save(buf, F.tiny_motion(3))
    return _positions(sub, "named.npy", buf.getvalue())


# --- AIST++ ----------------------------------------------------------------------------------------------
def _aist(folder, data: bytes, name="gBR_sBM_cAll_d04_mBR0_ch01.pkl"):
    from core.data.aistpp import load_aistpp_motion
    p = _write(folder / "motions", name, data)
    return (lambda: load_aistpp_motion(p)), ".pkl"


@case("aistpp_pickle_runs_code", "AIST++ .pkl", "a pickle that calls os.system", "MotionFormatError",
      r"posix\.system is not allowed in an AIST\+\+ motion file")
def _(folder):
    return _aist(folder, b"cposix\nsystem\n(S'echo hacked'\ntR.")


@case("aistpp_string_of_2_60_bytes", "AIST++ .pkl", "a pickle declaring a 2^60-byte string", "MotionFormatError",
      r"not a readable AIST\+\+ motion pickle")
def _(folder):
    return _aist(folder, b"\x80\x04\x8d" + struct.pack("<Q", 1 << 60) + b"abc.")


@case("aistpp_missing_key", "AIST++ .pkl", "a motion without 'smpl_trans'", "MotionFormatError", r"lacks 'smpl_trans'")
def _(folder):
    d = F.aistpp_dict()
    del d["smpl_trans"]
    return _aist(folder, pickle.dumps(d, protocol=4))


@case("aistpp_frame_mismatch", "AIST++ .pkl", "3 translations for 4 poses", "MotionFormatError",
      r"smpl_trans has 3 frames but smpl_poses 4")
def _(folder):
    d = F.aistpp_dict()
    d["smpl_trans"] = d["smpl_trans"][:3]
    return _aist(folder, pickle.dumps(d, protocol=4))


@case("aistpp_zero_scaling", "AIST++ .pkl", "smpl_scaling 0", "MotionFormatError", r"smpl_scaling must be one positive number")
def _(folder):
    d = F.aistpp_dict()
    d["smpl_scaling"] = np.zeros(1)
    return _aist(folder, pickle.dumps(d, protocol=4))


@case("aistpp_file_too_large", "AIST++ .pkl", "a 70 MB pickle", "MotionFormatError",
      r"the motion pickle is 70\.0 MiB; the limit is 64\.0 MiB")
def _(folder):
    from core.data.aistpp import load_aistpp_motion
    (folder / "motions").mkdir(exist_ok=True)
    p = _sparse(folder / "motions", "big.pkl", 70 << 20, b"\x80\x04")
    return (lambda: load_aistpp_motion(p)), "big.pkl"


# --- HumanML3D -------------------------------------------------------------------------------------------
def _hml(folder, captions: bytes | None = None, motion: bytes | None = None, subclips=False):
    from core.data.humanml3d import HumanML3DDataset
    root = F.seed_humanml3d(folder)
    if captions is not None:
        (root / "texts" / "000001.txt").write_bytes(captions)
    if motion is not None:
        (root / "new_joints" / "000001.npy").write_bytes(motion)
    ds = HumanML3DDataset(root)
    return (lambda: ds.load_subclips("000001") if subclips else ds.load("000001")), "000001"


@case("humanml3d_backwards_span", "HumanML3D", "a caption span from 3.0 s to 1.0 s", "MotionFormatError",
      r"sub-clip span 3\.0\.\.1\.0 s is not a valid interval")
def _(folder):
    return _hml(folder, b"a person walks#a/DET#3.0#1.0\n")


@case("humanml3d_caption_too_long", "HumanML3D", "a caption of 2,000 characters", "MotionFormatError",
      r"the caption is 2,000 characters long; the limit is 1,000")
def _(folder):
    return _hml(folder, b"w" * 2000 + b"#x#0.0#0.0\n")


@case("humanml3d_caption_not_utf8", "HumanML3D", "a caption file in Latin-1", "MotionFormatError",
      r"the caption file is not UTF-8 text")
def _(folder):
    return _hml(folder, "une personne s'élance#x#0.0#0.0\n".encode("latin-1"))


@case("humanml3d_wrong_joints", "HumanML3D", "a motion of 24 joints", "MotionFormatError",
      r"expected \(frames, 22, 3\) joint positions, got \(5, 24, 3\)")
def _(folder):
    return _hml(folder, motion=_npy((5, 24, 3)))


# --- Dance with Melody ------------------------------------------------------------------------------------
def _dance(folder, doc=None, config=None, raw: str | None = None):
    d = F.seed_dance_melody(folder)
    if raw is not None:
        (d / "skeletons.json").write_text(raw)
    elif doc is not None:
        (d / "skeletons.json").write_text(json.dumps(doc))
    if config is not None:
        (d / "config.json").write_text(json.dumps(config))
    return _load_motion(d), "json"


@case("dance_melody_22_points", "Dance with Melody", "frames of 22 points instead of 23", "MotionFormatError",
      r'"skeletons" must have shape \(frames, 23, 3\), got \(30, 22, 3\)')
def _(folder):
    doc = F.dance_melody_doc()
    doc["skeletons"] = [fr[:22] for fr in doc["skeletons"]]
    return _dance(folder, doc)


@case("dance_melody_center_short", "Dance with Melody", "29 centres for 30 frames", "MotionFormatError",
      r'"center" has 29 frames but "skeletons" has 30')
def _(folder):
    doc = F.dance_melody_doc()
    doc["center"] = doc["center"][:29]
    return _dance(folder, doc)


@case("dance_melody_length_mismatch", "Dance with Melody", '"length": 40 over 30 frames', "MotionFormatError",
      r'"length" says 40 frames but the file holds 30 \(truncated\?\)')
def _(folder):
    return _dance(folder, dict(F.dance_melody_doc(), length=40))


@case("dance_melody_value_1e300", "Dance with Melody", "a point at 1e300 cm", "MotionFormatError",
      r"the dance holds a value of 1e\+300; the limit is 1e\+09")
def _(folder):
    doc = F.dance_melody_doc()
    doc["skeletons"][3][4][1] = 1e300
    return _dance(folder, doc)


@case("dance_melody_nested", "Dance with Melody", "skeletons.json nested 100,000 lists deep", "MotionFormatError",
      r"skeleton data is nested too deeply to be read")
def _(folder):
    return _dance(folder, raw='{"center": [], "skeletons": ' + "[" * 100000 + "]" * 100000 + "}")


@case("dance_melody_file_too_large", "Dance with Melody", "a 20 MB skeletons.json", "MotionFormatError",
      r"skeleton data is 20\.0 MiB; the limit is 16\.0 MiB")
def _(folder):
    d = F.seed_dance_melody(folder)
    _sparse(d, "skeletons.json", 20 << 20, b'{"center": [')
    return _load_motion(d), "skeletons.json"


@case("dance_melody_start_negative", "Dance with Melody", 'config.json "start_position": -25', "MotionFormatError",
      r'"start_position" must be a song frame up to 90000 \(an hour at 25 fps\) and >= 0, got -25')
def _(folder):
    return _dance(folder, config={"start_position": -25, "end_position": 80})


# --- projects and autosaves ----------------------------------------------------------------------------
@case("project_13_gb_zero_array", "project (.mofusion)", "arrays.npz holding a 13 GB zero array (13 MB on disk)",
      "ProjectError", r"arrays\.npz declares 12\.1 GiB of uncompressed data; the limit is 4\.0 GiB")
def _(folder):
    member = F.zero_bomb_npy_member("motion.npy", (49_242_424, 22, 3))
    inner = F.zip_with_member([member])
    p = _write(folder, "bomb.mofusion", F.project_with_arrays(F.project_json_for(49_242_424), inner))
    return _load_project(p), "bomb.mofusion"


@case("project_motion_frames_over_limit", "project (.mofusion)", "a motion declared 1,000,000 frames long (zeros)",
      "ProjectError", r"the frame count of the motion is 1,000,000 frames; the limit is 432,000 frames")
def _(folder):
    inner = F.zip_with_member([F.zero_bomb_npy_member("motion.npy", (1_000_000, 22, 3))])
    p = _write(folder, "long.mofusion", F.project_with_arrays(F.project_json_for(1_000_000), inner))
    return _load_project(p), "long.mofusion"


@case("project_zero_array_bad_checksum", "project (.mofusion)", "a 400,000-frame zero motion whose CRC is wrong",
      "ProjectError", r"the array 'motion' \(the motion\) in arrays\.npz is damaged \(Bad CRC-32")
def _(folder):
    name, data, (size, crc) = F.zero_bomb_npy_member("motion.npy", (400_000, 22, 3))
    inner = F.zip_with_member([(name, data, (size, crc ^ 1))])
    p = _write(folder, "crc.mofusion", F.project_with_arrays(F.project_json_for(400_000), inner))
    return _load_project(p), "crc.mofusion"


@case("project_outer_zip_bomb", "project (.mofusion)", "arrays.npz itself deflated 500-fold", "ProjectError",
      r"arrays\.npz in the project file is compressed \d+-fold .* possible zip bomb")
def _(folder):
    inner = F.zip_with_member([("pad.npy", _npy((300_000, 22, 3)), None),
                               ("motion.npy", _npy((3, 22, 3)), None)])
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        z.writestr("project.json", F.project_json_for(3), compress_type=zipfile.ZIP_DEFLATED)
        z.writestr("arrays.npz", inner, compress_type=zipfile.ZIP_DEFLATED)
    return _load_project(_write(folder, "outer.mofusion", buf.getvalue())), "outer.mofusion"


@case("project_100000_members", "project (.mofusion)", "a zip directory declaring 100,000 members", "ProjectError",
      r"declares 100,000 members; the limit is 10,000")
def _(folder):
    archive = bytearray(F.zip_with_member([("project.json", b"{}", None)]))
    z64 = archive.rfind(b"PK\x06\x06")
    struct.pack_into("<QQ", archive, z64 + 24, 100_000, 100_000)     # the zip64 end record's entry counts
    patched = archive
    return _load_project(_write(folder, "members.mofusion", bytes(patched))), "members.mofusion"


@case("project_bzip2_member", "project (.mofusion)", "arrays.npz compressed with bzip2", "ProjectError",
      r"uses zip compression method 12; only stored and deflated members are read")
def _(folder):
    seed = F.seed_project(folder)
    with zipfile.ZipFile(seed) as z:
        pj, arrays = z.read("project.json"), z.read("arrays.npz")
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        z.writestr("project.json", pj, compress_type=zipfile.ZIP_DEFLATED)
        z.writestr("arrays.npz", arrays, compress_type=zipfile.ZIP_BZIP2)
    return _load_project(_write(folder, "bz2.mofusion", buf.getvalue())), "bz2.mofusion"


@case("project_encrypted_member", "project (.mofusion)", "project.json flagged as encrypted", "ProjectError",
      r"project\.json in the project file is encrypted")
def _(folder):
    data = bytearray(F.seed_project(folder).read_bytes())
    cd = data.find(b"PK\x01\x02")
    while cd >= 0:
        n = struct.unpack_from("<H", data, cd + 28)[0]
        if data[cd + 46:cd + 46 + n] == b"project.json":
            struct.pack_into("<H", data, cd + 8, struct.unpack_from("<H", data, cd + 8)[0] | 1)
        cd = data.find(b"PK\x01\x02", cd + 4)
    return _load_project(_write(folder, "locked.mofusion", bytes(data))), "locked.mofusion"


@case("project_json_too_large", "project (.mofusion)", "a 5 MB project.json", "ProjectError",
      r"project\.json in the project file declares 5\.0 MiB; the limit is 4\.0 MiB")
def _(folder):
    doc = json.loads(F.project_json_for(3))
    doc["settings"] = {"pad": "x" * (5 << 20)}
    inner = F.zip_with_member([("motion.npy", _npy((3, 22, 3)), None)])
    return _load_project(_write(folder, "bigjson.mofusion", F.project_with_arrays(json.dumps(doc).encode(), inner))), \
        "bigjson.mofusion"


@case("project_json_nested_deep", "project (.mofusion)", "settings nested 100,000 levels deep", "ProjectError",
      r"project\.json is nested too deeply to be read")
def _(folder):
    text = F.project_json_for(3).decode().replace('"settings": {}', '"settings": ' + "[" * 100000 + "]" * 100000)
    inner = F.zip_with_member([("motion.npy", _npy((3, 22, 3)), None)])
    return _load_project(_write(folder, "nested.mofusion", F.project_with_arrays(text.encode(), inner))), "nested.mofusion"


@case("project_text_prompt_too_long", "project (.mofusion)", "a text prompt of 5,000 characters", "ProjectError",
      r"the text prompt's length is 5,000 characters; the limit is 1,000 characters")
def _(folder):
    return _load_project(_rezip_project(folder, "prompt.mofusion", lambda d: d.update(text_prompt="x" * 5000))), \
        "prompt.mofusion"


@case("project_too_many_pins", "project (.mofusion)", "20,000 pins", "ProjectError",
      r"the number of pins in project\.json is 20,000; the limit is 10,000")
def _(folder):
    return _load_project(_rezip_project(folder, "pins.mofusion", lambda d: d.update(pins=d["pins"] * 20000))), \
        "pins.mofusion"


@case("project_array_named_twice", "project (.mofusion)", "a candidate naming the motion's array", "ProjectError",
      r"names the array 'motion' twice \(the motion and candidate 1\)")
def _(folder):
    return _load_project(_rezip_project(folder, "twice.mofusion", lambda d: d.update(candidates=["motion"]))), \
        "twice.mofusion"


@case("project_pin_outside_motion", "project (.mofusion)", "a pin on frames 290-320 of a 12-frame motion",
      "ProjectError", r"pin 1 covers frames 290-320 but the motion has 12 frames")
def _(folder):
    def edit(d):
        d["pins"][0]["frames"] = [290, 320]
    return _load_project(_rezip_project(folder, "pin.mofusion", edit)), "pin.mofusion"


@case("project_nan_motion", "project (.mofusion)", "a NaN in the motion", "ProjectError",
      r"the motion contains NaN or infinite values")
def _(folder):
    seed = F.seed_project(folder)
    with zipfile.ZipFile(seed) as z:
        pj, inner_bytes = z.read("project.json"), z.read("arrays.npz")
    with zipfile.ZipFile(io.BytesIO(inner_bytes)) as z:
        members = {n: z.read(n) for n in z.namelist()}
    m = np.load(io.BytesIO(members["motion.npy"]))
    m[3, 4, 1] = np.nan
    buf = io.BytesIO()
    np.save(buf, m)
    members["motion.npy"] = buf.getvalue()
    inner = io.BytesIO()
    with zipfile.ZipFile(inner, "w") as z:
        for n, d in members.items():
            z.writestr(n, d)
    return _load_project(_write(folder, "nan.mofusion", F.project_with_arrays(pj, inner.getvalue()))), "nan.mofusion"


@case("project_from_newer_version", "project (.mofusion)", "schema_version 2", "ProjectError",
      r"saved by a newer MoFusion \(schema 2\)")
def _(folder):
    return _load_project(_rezip_project(folder, "newer.mofusion", lambda d: d.update(schema_version=2))), \
        "newer.mofusion"


@case("autosave_damaged", "autosave", "an autosave cut off in the middle", "ProjectError",
      r"cannot open 0123abcd\.mofusion: it is not a MoFusion project \(not a zip archive, or its end is cut off\)")
def _(folder):
    from core.project import AutosaveStore
    store = AutosaveStore(folder / "autosave")
    data = F.seed_project(folder).read_bytes()
    (folder / "autosave" / "0123abcd.mofusion").write_bytes(data[: len(data) // 2])
    return (lambda: store.recover("0123abcd")), "0123abcd.mofusion"


# --- motion .npz -----------------------------------------------------------------------------------------
def _npz(folder, name, members: dict[str, bytes]):
    from core.io.npz import load_motion_npz
    p = _write(folder, name, F.zip_with_member([(k, v, None) for k, v in members.items()]))
    return (lambda: load_motion_npz(p)), name


@case("npz_zero_bomb", "motion .npz", "positions declared 20 GB (zeros, 20 MB on disk)", "MotionFileError",
      r"declares 18\.6 GiB of uncompressed data; the limit is 4\.0 GiB")
def _(folder):
    from core.io.npz import load_motion_npz
    p = _write(folder, "bomb.npz", F.zip_with_member([F.zero_bomb_npy_member("positions.npy", (75_757_575, 22, 3))]))
    return (lambda: load_motion_npz(p)), "bomb.npz"


@case("npz_pickled_positions", "motion .npz", "positions stored as a pickled object array", "MotionFileError",
      r"the array 'positions' in the archive holds object, not numbers")
def _(folder):
    buf = io.BytesIO()
    np.save(buf, np.array([{"a": 1}], dtype=object), allow_pickle=True)
    return _npz(folder, "obj.npz", {"positions.npy": buf.getvalue(), "fps.npy": _npy(()), "skeleton.npy": _npy((), "<U2")})


@case("npz_single_array", "motion .npz", "a plain .npy saved under a .npz name", "MotionFileError",
      r"holds a single array, not a motion \.npz")
def _(folder):
    from core.io.npz import load_motion_npz
    p = _write(folder, "plain.npz", _npy((3, 22, 3)))
    return (lambda: load_motion_npz(p)), "plain.npz"


@case("npz_nan_fps", "motion .npz", "fps NaN", "MotionFileError", r"fps must be a positive number, not nan")
def _(folder):
    from core.io.npz import load_motion_npz, save_motion_npz
    from core.skeleton import SMPL22
    p = save_motion_npz(folder / "fps.npz", F.tiny_motion(3), 30, SMPL22)
    with zipfile.ZipFile(p) as z:
        m = {n: z.read(n) for n in z.namelist()}
    buf = io.BytesIO()
    np.save(buf, np.float64("nan"))
    m["fps.npy"] = buf.getvalue()
    p.write_bytes(F.zip_with_member([(k, v, None) for k, v in m.items()]))
    return (lambda: load_motion_npz(p)), "fps.npz"


@case("npz_bad_skeleton", "motion .npz", "a skeleton entry that is not a skeleton", "MotionFileError",
      r"the skeleton entry is not a valid skeleton description")
def _(folder):
    from core.io.npz import load_motion_npz, save_motion_npz
    from core.skeleton import SMPL22
    p = save_motion_npz(folder / "skel.npz", F.tiny_motion(3), 30, SMPL22)
    with zipfile.ZipFile(p) as z:
        m = {n: z.read(n) for n in z.namelist()}
    buf = io.BytesIO()
    np.save(buf, np.str_('{"name": 3}'))
    m["skeleton.npy"] = buf.getvalue()
    p.write_bytes(F.zip_with_member([(k, v, None) for k, v in m.items()]))
    return (lambda: load_motion_npz(p)), "skel.npz"


@case("npz_duration_huge", "motion .npz", "fps 1e-9 (three frames over 2,000,000,000 s)", "MotionFileError",
      r"the motion's duration at 1e-09 fps is 2e\+09 s; the limit is 3,600 s")
def _(folder):
    from core.io.npz import load_motion_npz, save_motion_npz
    from core.skeleton import SMPL22
    p = save_motion_npz(folder / "slow.npz", F.tiny_motion(3), 1e-9, SMPL22)
    return (lambda: load_motion_npz(p)), "slow.npz"


# --- checkpoints -----------------------------------------------------------------------------------------
def _small_checkpoint(folder: Path) -> Path:
    """A checkpoint of one 4-value tensor and a valid config: its messages do not depend on the model."""
    import torch

    from core.io.checkpoint import save_checkpoint
    from core.testing import tiny_config
    _, config = tiny_config()
    return save_checkpoint(folder, {"w": torch.zeros(4)}, config, card_markdown="# a test checkpoint\n")


def _ckpt(folder, name, edit_weights=None, edit_config=None, card: bytes | None = None):
    from core.io.checkpoint import load_checkpoint
    ck = _small_checkpoint(folder / name)
    if edit_weights is not None:
        (ck / "model.safetensors").write_bytes(edit_weights((ck / "model.safetensors").read_bytes()))
    if edit_config is not None:
        cfg = json.loads((ck / "config.json").read_text())
        out = edit_config(cfg)
        (ck / "config.json").write_text(out if isinstance(out, str) else json.dumps(cfg))
    if card is not None:
        (ck / "MODEL_CARD.md").write_bytes(card)
    return (lambda: load_checkpoint(ck)), name


def _header_edit(fn):
    def edit(raw: bytes) -> bytes:
        n = int.from_bytes(raw[:8], "little")
        head = json.loads(raw[8:8 + n])
        fn(head)
        new = json.dumps(head).encode()
        return len(new).to_bytes(8, "little") + new + raw[8 + n:]
    return edit


@case("checkpoint_header_claims_2_60", "checkpoint", "a safetensors header claiming 2^60 bytes", "CheckpointError",
      r"its header claims 1152921504606846976 bytes but the file has")
def _(folder):
    return _ckpt(folder, "h60", edit_weights=lambda raw: (1 << 60).to_bytes(8, "little") + raw[8:])


@case("checkpoint_tensor_of_10_12", "checkpoint", "a tensor declared of 10^12 elements", "CheckpointError",
      r"tensor 'w' of shape \(1000000000000,\) F32 should take 4000000000000 bytes")
def _(folder):
    def fn(head):
        k = next(k for k in head if k != "__metadata__")
        head[k]["shape"] = [10 ** 12]
    return _ckpt(folder, "t12", edit_weights=_header_edit(fn))


@case("checkpoint_header_too_large", "checkpoint", "a safetensors header of 20 MB", "CheckpointError",
      r"its header length is 20\.0 MiB; the limit is 16\.0 MiB")
def _(folder):
    def big(raw):
        return (20 << 20).to_bytes(8, "little") + b"{" + b" " * ((20 << 20) + 100)
    return _ckpt(folder, "hbig", edit_weights=big)


@case("checkpoint_pickle", "checkpoint", "a torch.save .pt file", "CheckpointError",
      r"is a pickle file; MoFusion only loads safetensors")
def _(folder):
    from core.io.checkpoint import load_checkpoint
    p = _write(folder, "model.pt", b"\x80\x02}q\x00.")
    return (lambda: load_checkpoint(p)), "model.pt"


@case("checkpoint_config_newer", "checkpoint", "config.json of format_version 3", "CheckpointError",
      r"written by a newer MoFusion \(format 3\)")
def _(folder):
    return _ckpt(folder, "newer", edit_config=lambda c: c.update(format_version=3))


@case("checkpoint_config_nested_deep", "checkpoint", "a config.json nested 100,000 levels deep", "CheckpointError",
      r"config\.json is nested too deeply to be read")
def _(folder):
    return _ckpt(folder, "deepcfg", edit_config=lambda c: "[" * 100000 + "]" * 100000)


@case("checkpoint_config_giant_model", "checkpoint", "a config whose model is larger than the weights it comes with",
      "CheckpointError", r"its config describes a model larger than its weights \(more than 4 values\)")
def _(folder):
    from core.io.checkpoint import build_model_checked, load_checkpoint
    from core.model import MoFusionUNet, UNetConfig
    ck = _small_checkpoint(folder / "giant")
    state, config, _ = load_checkpoint(ck)
    cfg = dict(config["model"], base_channels=8192)
    return (lambda: build_model_checked(lambda: MoFusionUNet(UNetConfig.from_dict(cfg)), state, str(ck))), "giant"


@case("checkpoint_card_too_large", "checkpoint", "a 2 MB MODEL_CARD.md", "CheckpointError",
      r"MODEL_CARD\.md is 2\.0 MiB; the limit is 1\.0 MiB")
def _(folder):
    return _ckpt(folder, "card", card=b"#" * (2 << 20))


# --- audio -----------------------------------------------------------------------------------------------
def _audio(p, **kw):
    from core.features.audio import load_audio
    return (lambda: load_audio(p, **kw)), p.name


@case("audio_png_named_wav", "audio", "a PNG image named song.wav", "AudioError", r"not an audio file \(it looks like a PNG image\)")
def _(folder):
    return _audio(_write(folder, "song.wav", b"\x89PNG\r\n\x1a\n" + b"\0" * 100))


@case("audio_truncated_wav", "audio", "a WAV cut to half its length", "AudioError", r"is truncated")
def _(folder):
    data = F.seed_audio(folder)["wav"].read_bytes()
    return _audio(_write(folder, "cut.wav", data[: len(data) // 2]))


@case("audio_two_hours", "audio", "a two-hour WAV (default limit 20 minutes)", "AudioError",
      r"is 7200 s long; the limit is 1200 s")
def _(folder):
    import soundfile as sf
    p = folder / "long.wav"
    with sf.SoundFile(p, "w", samplerate=1000, channels=1, subtype="PCM_U8") as f:
        f.write(np.zeros(7200 * 1000, np.float32))
    return _audio(p)


@case("audio_100_channels", "audio", "a WAV of 100 channels", "AudioError", r"declares 100 channels; the limit is 64")
def _(folder):
    import soundfile as sf
    p = folder / "wide.wav"
    sf.write(p, np.zeros((10, 100), np.float32), 8000, subtype="PCM_16")
    return _audio(p)


@case("audio_midi_as_audio", "audio", "notes.mid given as the song", "AudioError", r"a MIDI file of notes, not sound")
def _(folder):
    return _audio(_write(folder, "notes_song.mp3", F.seed_midi(folder).read_bytes()))


@case("audio_empty", "audio", "a 0-byte file", "AudioError", r"is empty \(0 bytes\)")
def _(folder):
    return _audio(_write(folder, "empty.ogg", b""))


@case("audio_nan_samples", "audio", "a float WAV holding NaN samples", "AudioError", r"contains NaN or infinite sample values")
def _(folder):
    import soundfile as sf
    p = folder / "nan.wav"
    y = np.zeros(800, np.float32)
    y[100] = np.nan
    sf.write(p, y, 8000, subtype="FLOAT")
    return _audio(p)


# --- beats and tempo maps -----------------------------------------------------------------------------------
def _beats(folder, name, doc):
    from core.features.beats import read_beats_json
    p = _write(folder, name, doc if isinstance(doc, str) else json.dumps(doc))
    return (lambda: read_beats_json(p)), name


@case("beats_json_not_a_list", "beats (.beats.json)", "{\"beats_seconds\": \"0.5\"}", "AudioError",
      r"expected a list of beat times in seconds")
def _(folder):
    return _beats(folder, "a.beats.json", {"beats_seconds": "0.5"})


@case("beats_json_backwards", "beats (.beats.json)", "beat times 0.5, 1.0, 0.7", "AudioError",
      r"beat times must not go backwards \(beat 2\)")
def _(folder):
    return _beats(folder, "b.beats.json", {"beats_seconds": [0.5, 1.0, 0.7]})


@case("beats_json_nan", "beats (.beats.json)", "a NaN beat time", "AudioError", r"contain NaN or infinite values")
def _(folder):
    return _beats(folder, "c.beats.json", '{"beats_seconds": [0.5, NaN]}')


@case("beats_json_too_many", "beats (.beats.json)", "300,000 beat times", "AudioError",
      r"the number of beats is 300,000 beats; the limit is 200,000 beats")
def _(folder):
    return _beats(folder, "d.beats.json", "[" + ",".join(["1"] * 300_000) + "]")


@case("beats_json_too_large", "beats (.beats.json)", "a 5 MB beat file", "AudioError",
      r"the beat file is 5\.0 MiB; the limit is 4\.0 MiB")
def _(folder):
    from core.features.beats import read_beats_json
    p = _sparse(folder, "e.beats.json", 5 << 20, b"[")
    return (lambda: read_beats_json(p)), "e.beats.json"


@case("midi_too_large", "tempo map (notes.mid)", "a 2 MB notes.mid", "AudioError", r"is 2\.0 MiB; the limit is 1\.0 MiB")
def _(folder):
    from core.features.beats import tempo_map_beats
    p = _sparse(folder, "big.mid", 2 << 20, b"MThd")
    return (lambda: tempo_map_beats(p)), "big.mid"


@case("midi_tempo_of_one_microsecond", "tempo map (notes.mid)", "a tempo of 1 microsecond a beat over an hour",
      "AudioError", r"the number of beats its tempo map gives over 3600\.0 s is 3,600,000,001; the limit is 200,000")
def _(folder):
    import mido

    from core.features.beats import tempo_map_beats
    mid = mido.MidiFile(ticks_per_beat=480)
    track = mido.MidiTrack([mido.MetaMessage("set_tempo", tempo=1, time=0), mido.MetaMessage("end_of_track", time=0)])
    mid.tracks.append(track)
    p = folder / "fast.mid"
    mid.save(p)
    return (lambda: tempo_map_beats(p, duration=3600.0)), "fast.mid"


@case("midi_not_midi", "tempo map (notes.mid)", "text saved as notes.mid", "AudioError", r"is not a readable MIDI file")
def _(folder):
    from core.features.beats import tempo_map_beats
    p = _write(folder, "text.mid", "tempo: 120 bpm\n")
    return (lambda: tempo_map_beats(p)), "text.mid"


@case("midi_smpte_division", "tempo map (notes.mid)", "a MIDI file with SMPTE time division", "AudioError",
      r"uses SMPTE time division, which has no beats")
def _(folder):
    from core.features.beats import tempo_map_beats
    data = bytearray(F.seed_midi(folder).read_bytes())
    data[12:14] = struct.pack(">h", -(25 << 8) | 40)
    p = _write(folder, "smpte.mid", bytes(data))
    return (lambda: tempo_map_beats(p)), "smpte.mid"


# --- request arguments (CLI and sampler) --------------------------------------------------------------------
@case("cli_seconds_1e9", "request (mofusion sample)", "--seconds 1e9", "CLIError",
      r"--seconds must be more than 0 and at most 1200, got 1e\+09")
def _(folder):
    return _cli("--seconds", "1e9", "--out", str(folder / "o.npz")), None


@case("cli_seconds_negative", "request (mofusion sample)", "--seconds -5", "CLIError",
      r"--seconds must be more than 0 and at most 1200, got -5")
def _(folder):
    return _cli("--seconds=-5", "--out", str(folder / "o.npz")), None


@case("cli_steps_0", "request (mofusion sample)", "--steps 0", "CLIError", r"--steps must be a whole number from 1 to 1000, got 0")
def _(folder):
    return _cli("--seconds", "2", "--steps", "0", "--out", str(folder / "o.npz")), None


@case("cli_guidance_nan", "request (mofusion sample)", "--guidance nan", "CLIError",
      r"--guidance must be at least 0 and at most 20, got nan")
def _(folder):
    return _cli("--seconds", "2", "--guidance", "nan", "--out", str(folder / "o.npz")), None


@case("cli_candidates_1000", "request (mofusion sample)", "--candidates 1000", "CLIError",
      r"--candidates must be a whole number from 1 to 256, got 1000")
def _(folder):
    return _cli("--seconds", "2", "--candidates", "1000", "--out", str(folder / "o.npz")), None


@case("cli_candidates_times_seconds", "request (mofusion sample)", "--candidates 200 --seconds 600", "CLIError",
      r"is 120000 s of motion; the limit is 12000 s")
def _(folder):
    return _cli("--seconds", "600", "--candidates", "200", "--out", str(folder / "o.npz")), None


@case("cli_seed_negative", "request (mofusion sample)", "--seed -1", "CLIError",
      r"--seed must be a whole number from 0 to 9223372036854775807, got -1")
def _(folder):
    return _cli("--seconds", "2", "--seed=-1", "--out", str(folder / "o.npz")), None


@case("cli_text_too_long", "request (mofusion sample)", "--text of 5,000 characters", "CLIError",
      r"--text is 5,000 characters long; the limit is 1,000")
def _(folder):
    return _cli("--seconds", "2", "--text", "x" * 5000, "--out", str(folder / "o.npz")), None


@case("cli_output_type", "request (mofusion sample)", "--out dance.txt", "CLIError", r"choose a \.npz or \.bvh file name")
def _(folder):
    return _cli("--seconds", "2", "--out", str(folder / "dance.txt")), "dance.txt"


@case("cli_missing_audio", "request (mofusion sample)", "--audio of a file that does not exist", "CLIError",
      r"--audio .*nosong\.ogg: no such file")
def _(folder):
    return _cli("--audio", str(folder / "nosong.ogg"), "--out", str(folder / "o.npz")), "nosong.ogg"


@case("sampler_frames_over_limit", "request (sampler)", "SampleRequest(n_frames=1,000,000)", "ValueError",
      r"n_frames must be an integer from 1 to 36000, got 1000000")
def _(folder):
    from core.diffusion.sampler import SampleRequest, validate_request
    return (lambda: validate_request(SampleRequest(n_frames=1_000_000), 22)), None


@case("pipeline_request_frames", "request (pipeline, GUI)", "Pipeline.request(n_frames=10^9)",
      "ValueError", r"a request is 1 to 36000 frames long, got 1000000000")
def _(folder):
    from core.pipeline import Pipeline
    from core.testing import make_tiny_checkpoint
    pipe = Pipeline.from_checkpoint(make_tiny_checkpoint(folder / "tiny", window=16), device="cpu")
    return (lambda: pipe.request(10 ** 9, music=None)), None


# --- paths that are not regular files: a FIFO blocks a plain open() until a writer comes, a device never ends ---
def _special(folder: Path, name: str, kind: str) -> Path:
    """``folder/name`` as a named pipe (``fifo``), a folder (``dir``) or a link to ``/dev/zero`` (``zero``)."""
    import os
    p = folder / name
    if kind == "fifo":
        os.mkfifo(p)
    elif kind == "dir":
        p.mkdir()
    else:
        p.symlink_to("/dev/zero")
    return p


def _opener(module: str, function: str):
    def call(path):
        import importlib
        return lambda: getattr(importlib.import_module(module), function)(path)
    return call


# (case, format, input, error, pattern, file name, what it is, the opener given the path)
_SPECIAL = [
    ("project_fifo", "project (.mofusion)", "a named pipe (FIFO) given as the project", "ProjectError",
     r"cannot open pipe\.mofusion: the file is a named pipe \(FIFO\), not a regular file", "pipe.mofusion", "fifo",
     _load_project),
    ("project_dev_zero", "project (.mofusion)", "a link to /dev/zero given as the project", "ProjectError",
     r"the file is a character device, not a regular file", "zero.mofusion", "zero", _load_project),
    ("project_folder", "project (.mofusion)", "a folder named like a project", "ProjectError",
     r"the file is a folder, not a regular file", "dir.mofusion", "dir", _load_project),
    ("npz_fifo", "motion .npz", "a named pipe given as the motion", "MotionFileError",
     r"motion file .*pipe\.npz is a named pipe \(FIFO\), not a regular file", "pipe.npz", "fifo",
     _opener("core.io.npz", "load_motion_npz")),
    ("bvh_dev_zero", "BVH", "a link to /dev/zero given as the motion", "MotionFormatError",
     r"zero\.bvh: the file is a character device, not a regular file", "zero.bvh", "zero",
     _opener("core.data.bvh", "load_bvh")),
    ("beats_json_fifo", "beats (.beats.json)", "a named pipe beside the song as its beat file", "AudioError",
     r"the beat file is a named pipe \(FIFO\), not a regular file", "song.beats.json", "fifo",
     _opener("core.features.beats", "read_beats_json")),
    ("cli_audio_fifo", "request (mofusion sample)", "--audio of a named pipe", "CLIError",
     r"--audio .*pipe\.ogg is a named pipe \(FIFO\), not a regular file", "pipe.ogg", "fifo",
     lambda p: _cli("--audio", str(p), "--out", str(p.parent / "o.npz"))),
    ("cli_keyframes_folder", "request (mofusion sample)", "--keyframes of a folder", "CLIError",
     r"--keyframes .*dances is a folder, not a regular file", "dances", "dir",
     lambda p: _cli("--keyframes", str(p), "--seconds", "2", "--out", str(p.parent / "o.npz"))),
    ("cli_checkpoint_fifo", "request (mofusion sample)", "--checkpoint of a named pipe", "CLIError",
     r"--checkpoint .*model\.safetensors is a named pipe \(FIFO\), not a regular file", "model.safetensors", "fifo",
     lambda p: _cli("--checkpoint", str(p), "--seconds", "2", "--out", str(p.parent / "o.npz"))),
]
for _name, _fmt, _what, _error, _pattern, _file, _kind, _open in _SPECIAL:
    case(_name, _fmt, _what, _error, _pattern)(
        lambda folder, file=_file, kind=_kind, opener=_open: (opener(_special(folder, file, kind)), file))


@case("autosave_fifo", "autosave", "an autosave and its lock that are named pipes", "ProjectError",
      r"cannot open 0123abcd\.mofusion: the file is a named pipe \(FIFO\)")
def _(folder):
    from core.project import AutosaveStore
    store = AutosaveStore(folder / "autosave")
    _special(folder / "autosave", "0123abcd.mofusion", "fifo")
    _special(folder / "autosave", "0123abcd.lock", "fifo")
    return (lambda: [store.recover(e.id) for e in store.pending()]), "0123abcd.mofusion"


@case("project_song_relocated_to_fifo", "project (.mofusion)", "a named pipe chosen as the project's missing song",
      "ProjectError", r"the audio file .*song\.wav is a named pipe \(FIFO\), not a regular file")
def _(folder):
    from core.project import relocate_audio
    song = _special(folder, "song.wav", "fifo")
    return (lambda: relocate_audio(F.tiny_project(), song)), "song.wav"


@case("checkpoint_weights_fifo", "checkpoint", "a checkpoint folder whose model.safetensors is a named pipe",
      "CheckpointError", r"model\.safetensors is a named pipe \(FIFO\), not a regular file")
def _(folder):
    from core.io.checkpoint import load_checkpoint_config
    ckpt = _small_checkpoint(folder)
    (ckpt / "model.safetensors").unlink()
    _special(ckpt, "model.safetensors", "fifo")
    return (lambda: load_checkpoint_config(ckpt)), "model.safetensors"


@case("video_song_fifo", "video (.mp4)", "a named pipe given as the video's music", "VideoError",
      r"the audio file .*music\.wav is a named pipe \(FIFO\), not a regular file")
def _(folder):
    from core.io.video import write_video
    song = _special(folder, "music.wav", "fifo")
    frames = [np.zeros((8, 8, 3), np.uint8)]
    return (lambda: write_video(frames, 30.0, folder / "out.mp4", audio_path=song)), "music.wav"


@case("cli_audio_dev_zero", "request (mofusion sample)", "--audio /dev/zero", "CLIError",
      r"--audio /dev/zero is a character device, not a regular file")
def _(folder):
    return _cli("--audio", "/dev/zero", "--out", str(folder / "o.npz")), "/dev/zero"


# --- running and rendering ----------------------------------------------------------------------------------
def run(c: Case, folder: Path) -> BaseException:
    """Build and run case ``c`` in ``folder``; returns the error (AssertionError if none was raised)."""
    folder.mkdir(parents=True, exist_ok=True)
    call, _ = c.build(folder)
    try:
        call()
    except Exception as e:  # noqa: BLE001 - the test checks the type
        return e
    raise AssertionError(f"{c.name}: the bad input was accepted")


def normalise(message: str, folder: Path) -> str:
    text = message.replace(str(folder) + "/", "").replace(str(folder), "")
    for d in sorted({str(p) for p in folder.rglob("*") if p.is_dir()}, key=len, reverse=True):
        text = text.replace(d.replace(str(folder) + "/", "") + "/", "")
    text = text.replace("|", "\\|").replace("\n", " ")
    return text if len(text) <= 300 else text[:297] + "..."


def render(rows: list[tuple[Case, str]]) -> str:
    lines = ["# Bad inputs and how they are refused", "",
             "Every row is a test (`tests/robustness/test_catalogue.py`): the input is built, loaded, and must be "
             "refused with the error named here and a message that names the file and the problem. The messages "
             "are the ones the code produces (the test regenerates this table and fails if it differs; "
             "`python tests/robustness/catalogue.py` rewrites it). The limits are in `core/limits.py` and the "
             "README.", "",
             f"{len(rows)} cases.", "",
             "| # | case | format | input | error | message |", "|---|---|---|---|---|---|"]
    for i, (c, message) in enumerate(rows, start=1):
        lines.append(f"| {i} | `{c.name}` | {c.format} | {c.input.replace('|', chr(92) + '|')} | {c.error} | {message} |")
    return "\n".join(lines) + "\n"


def render_all(root: Path) -> str:
    rows = []
    for c in CASES:
        folder = root / c.name
        rows.append((c, normalise(str(run(c, folder)), folder)))
    return render(rows)


def main(argv=None) -> int:
    import tempfile
    p = argparse.ArgumentParser(description="rewrite docs/bad_inputs.md from the catalogue")
    p.parse_args(argv)
    with tempfile.TemporaryDirectory() as d:
        DOC.write_text(render_all(Path(d)))
    print(f"wrote {DOC} ({len(CASES)} cases)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
