"""Shared pieces of the robustness tests: valid seed files of every format, mutations, zip bombs.

The budget (:func:`budget`) is the generated or mutated inputs per parser, derandomised so the suite is
repeatable: 1000 in the long runs (``pytest --long`` or ``MOFUSION_LONG_TESTS=1``, CI's second pass), 100 in the
README's test command; ``MOFUSION_FUZZ_EXAMPLES=20000`` raises the budget and draws fresh random inputs.
"""
from __future__ import annotations

import io
import json
import os
import pickle
import struct
import zipfile
import zlib
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, Phase, settings
from hypothesis import strategies as st

from core.skeleton import SMPL22
from core.testing import rest_pose

LARGE_RUN = "MOFUSION_FUZZ_EXAMPLES" in os.environ


def budget() -> int:
    """Inputs per parser: ``$MOFUSION_FUZZ_EXAMPLES``, else 1000 in the long runs (CI's second pass; ``--long``
    sets ``MOFUSION_LONG_TESTS`` when pytest starts, tests/conftest.py) and 100 in the README's test command.
    Read when a test is decorated, after pytest has read its options."""
    long_run = os.environ.get("MOFUSION_LONG_TESTS") == "1"
    return int(os.environ.get("MOFUSION_FUZZ_EXAMPLES", "1000" if long_run else "100"))


def fuzz(examples: int | None = None):
    """Hypothesis settings of a fuzz test: ``examples`` of a 1000-input budget (default all of it), scaled to
    :func:`budget`; no deadline, no database."""
    full = budget()
    if examples is not None and full < 1000:       # a short run: the same share of a smaller budget
        examples = max(10, examples * full // 1000)
    n = full if examples is None else (examples if not LARGE_RUN else max(examples, full // 10))
    return settings(max_examples=n, deadline=None, database=None, derandomize=not LARGE_RUN,
                    suppress_health_check=list(HealthCheck),
                    phases=[Phase.explicit, Phase.generate, Phase.shrink])


# --- mutations -------------------------------------------------------------------------------------------
INTERESTING = [b"nan", b"NaN", b"inf", b"-inf", b"-1", b"0", b"-0", b"1e308", b"1e309", b"1e-320", b"4294967296",
               b"99999999999999999999", b"9" * 400, b"", b" ", b"\n", b"\r", b"\t", b"\x00", b"\xff\xfe", b"\xc3",
               b"{", b"}", b"[", b"]", b"[[[[[[[[", b'"', b",", b":", b"null", b"true", b"-", b".", b"1.5",
               b"MOTION", b"HIERARCHY", b"ROOT", b"JOINT", b"End Site", b"OFFSET", b"CHANNELS", b"Frames:",
               b"Frame Time:", b"Frames: 1000000000", b"Frame Time: 0", b"Xrotation", b"begin", b"end", b":root",
               b":bonedata", b":hierarchy", b"root", b"dof rx ry rz", b"#", b"1000000", b"-1000000", b"65535"]

_pos = st.integers(0, 1 << 30)
edit = st.one_of(
    st.tuples(st.just("set"), _pos, st.integers(0, 255)),
    st.tuples(st.just("del"), _pos, st.integers(1, 64)),
    st.tuples(st.just("ins"), _pos, st.binary(max_size=12) | st.sampled_from(INTERESTING)),
    st.tuples(st.just("dup"), _pos, st.integers(1, 512), _pos),
    st.tuples(st.just("token"), _pos, st.sampled_from(INTERESTING)),
    st.tuples(st.just("cut"), _pos, st.just(0)),
)
mutations = st.lists(edit, min_size=1, max_size=6)


def mutate(data: bytes, edits) -> bytes:
    """Apply byte-level and token-level edits (positions taken modulo the length)."""
    b = bytearray(data)
    for op, pos, arg, *rest in edits:
        n = len(b)
        i = pos % (n + 1)
        if op == "set" and n:
            b[i % n] = arg
        elif op == "del":
            del b[i:i + arg]
        elif op == "ins":
            b[i:i] = arg
        elif op == "dup" and n:
            j = rest[0] % n
            b[i:i] = b[j:j + arg]
        elif op == "token" and n:
            # replace the whitespace- or punctuation-delimited token around position i
            sep = b" \t\r\n,:[]{}"
            a = i
            while a > 0 and b[a - 1] not in sep:
                a -= 1
            z = i
            while z < n and b[z] not in sep:
                z += 1
            b[a:z] = arg
        elif op == "cut":
            del b[i:]
    return bytes(b)


json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-(1 << 70), 1 << 70) | st.floats() | st.text(max_size=8),
    lambda kids: st.lists(kids, max_size=4) | st.dictionaries(st.text(max_size=6), kids, max_size=4),
    max_leaves=6)


json_paths = st.lists(st.integers(0, 1 << 16), min_size=1, max_size=4)
# one edit of a JSON document: its bytes mutated, or one of its values replaced by any JSON value
json_edit = st.one_of(st.tuples(st.just("bytes"), mutations),
                      st.tuples(st.just("value"), st.tuples(json_paths, json_values)))


def edit_json(seed: bytes, how) -> bytes:
    kind, arg = how
    if kind == "bytes":
        return mutate(seed, arg)
    path, value = arg
    return json.dumps(replace_in(json.loads(seed), path, value)).encode()


def replace_in(doc, path_choices: list[int], value):
    """A copy of the JSON ``doc`` with the element reached by following ``path_choices`` replaced."""
    doc = json.loads(json.dumps(doc))
    if not isinstance(doc, (dict, list)) or not doc:
        return value
    node = doc
    for k, choice in enumerate(path_choices):
        keys = list(node) if isinstance(node, dict) else list(range(len(node)))
        if not keys:
            break
        key = keys[choice % len(keys)]
        child = node[key]
        if k == len(path_choices) - 1 or not isinstance(child, (dict, list)) or not child:
            node[key] = value
            return doc
        node = child
    return doc


def expect_only(error: type[BaseException], fn, *args, names: str | tuple[str, ...] | None = None, **kw):
    """Call ``fn``; it may succeed or raise ``error`` (whose message must name ``names``, or one of them, when
    given), and nothing else. Returns the error or None."""
    try:
        fn(*args, **kw)
    except error as e:
        message = str(e)
        assert message.strip(), f"{type(e).__name__} without a message"
        if names is not None:
            options = (names,) if isinstance(names, str) else names
            assert any(n in message for n in options), f"the message does not name {names!r}: {message}"
        return e
    return None


# --- seed files: one small valid file of every format ----------------------------------------------------
def tiny_motion(n: int = 5, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return (rest_pose()[None] + 0.01 * rng.normal(size=(n, 22, 3))).astype(np.float32)


def seed_bvh(folder: Path) -> Path:
    from core.io.bvh_export import positions_to_bvh
    path = folder / "seed.bvh"
    positions_to_bvh(tiny_motion(4), SMPL22, 30, path)
    return path


# A CMU-like ASF skeleton (the CMU bone names and hierarchy, plausible directions, lengths in the CMU
# unit of 1/0.45 inch): small enough to fuzz, complete enough that a valid file retargets.
_ASF_BONES = [
    ("lhipjoint", (1, -1, 0.3), 2.4), ("lfemur", (0.34, -0.94, 0), 7.2), ("ltibia", (0.34, -0.94, 0), 7.4),
    ("lfoot", (0, -0.3, 1), 2.4), ("ltoes", (0, 0, 1), 1.2),
    ("rhipjoint", (-1, -1, 0.3), 2.4), ("rfemur", (-0.34, -0.94, 0), 7.2), ("rtibia", (-0.34, -0.94, 0), 7.4),
    ("rfoot", (0, -0.3, 1), 2.4), ("rtoes", (0, 0, 1), 1.2),
    ("lowerback", (0, 1, 0), 2.0), ("upperback", (0, 1, 0), 2.0), ("thorax", (0, 1, 0), 2.0),
    ("lowerneck", (0, 1, 0), 1.6), ("upperneck", (0, 1, 0), 1.6), ("head", (0, 1, 0), 1.6),
    ("lclavicle", (1, 0.2, 0), 3.2), ("lhumerus", (1, 0, 0), 5.0), ("lradius", (1, 0, 0), 3.5),
    ("lwrist", (1, 0, 0), 1.7), ("lhand", (1, 0, 0), 0.7), ("lfingers", (1, 0, 0), 0.6),
    ("lthumb", (1, 0, 0.5), 0.8),
    ("rclavicle", (-1, 0.2, 0), 3.2), ("rhumerus", (-1, 0, 0), 5.0), ("rradius", (-1, 0, 0), 3.5),
    ("rwrist", (-1, 0, 0), 1.7), ("rhand", (-1, 0, 0), 0.7), ("rfingers", (-1, 0, 0), 0.6),
    ("rthumb", (-1, 0, 0.5), 0.8),
]
_ASF_TREE = ["root lhipjoint rhipjoint lowerback", "lhipjoint lfemur", "lfemur ltibia", "ltibia lfoot",
             "lfoot ltoes", "rhipjoint rfemur", "rfemur rtibia", "rtibia rfoot", "rfoot rtoes",
             "lowerback upperback", "upperback thorax", "thorax lowerneck lclavicle rclavicle",
             "lowerneck upperneck", "upperneck head", "lclavicle lhumerus", "lhumerus lradius", "lradius lwrist",
             "lwrist lhand lthumb", "lhand lfingers", "rclavicle rhumerus", "rhumerus rradius", "rradius rwrist",
             "rwrist rhand rthumb", "rhand rfingers"]


def asf_text() -> str:
    lines = [":version 1.10", ":name fuzz", ":units", "  mass 1.0", "  length 0.45", "  angle deg",
             ":root", "   order TX TY TZ RX RY RZ", "   axis XYZ", "   position 0 0 0", "   orientation 0 0 0",
             ":bonedata"]
    for i, (name, d, length) in enumerate(_ASF_BONES, start=1):
        v = np.asarray(d, float) / np.linalg.norm(d)
        lines += ["  begin", f"     id {i}", f"     name {name}", f"     direction {v[0]:.6f} {v[1]:.6f} {v[2]:.6f}",
                  f"     length {length}", "     axis 0 0 0 XYZ", "    dof rx ry rz", "    limits (-180 180)",
                  "            (-180 180)", "            (-180 180)", "  end"]
    lines += [":hierarchy", "  begin"] + [f"    {t}" for t in _ASF_TREE] + ["  end"]
    return "\n".join(lines) + "\n"


def amc_text(frames: int = 3) -> str:
    lines = ["#!OML:ASF fuzz.asf", ":FULLY-SPECIFIED", ":DEGREES"]
    for f in range(1, frames + 1):
        lines.append(str(f))
        lines.append(f"root 0 {17.0 + 0.1 * f:.3f} 0 0 {f} 0")
        lines += [f"{name} {f * 0.5:.2f} 0 0" for name, _, _ in _ASF_BONES]
    return "\n".join(lines) + "\n"


def seed_asf_amc(folder: Path) -> tuple[Path, Path]:
    asf, amc = folder / "seed.asf", folder / "seed.amc"
    asf.write_text(asf_text())
    amc.write_text(amc_text())
    return asf, amc


def deepmimic_doc(frames: int = 3) -> dict:
    q = [1.0, 0.0, 0.0, 0.0]
    rows = []
    for f in range(frames):
        rows.append([1 / 30, 0.0, 0.85 + 0.01 * f, 0.0] + q + q + q + q + [0.1 * f] + q + q + [0.2] + q + [0.1] + q
                    + q + [0.2])
    return {"Loop": "wrap", "Frames": rows}


def seed_deepmimic(folder: Path) -> Path:
    path = folder / "humanoid3d_dance_a.txt"
    path.write_text(json.dumps(deepmimic_doc()))
    return path


def seed_positions_npy(folder: Path) -> Path:
    path = folder / "seed_positions.npy"
    np.save(path, tiny_motion(4))
    return path


def aistpp_dict(frames: int = 4) -> dict:
    rng = np.random.default_rng(1)
    return {"smpl_poses": (0.05 * rng.normal(size=(frames, 72))).astype(np.float32),
            "smpl_trans": np.tile(np.array([0.0, 90.0, 0.0], np.float32), (frames, 1)),
            "smpl_scaling": np.array([100.0], np.float32)}


def seed_aistpp(folder: Path) -> Path:
    motions = folder / "aist" / "motions"
    motions.mkdir(parents=True, exist_ok=True)
    path = motions / "gBR_sBM_cAll_d04_mBR0_ch01.pkl"
    path.write_bytes(pickle.dumps(aistpp_dict(), protocol=4))
    return path


def seed_humanml3d(folder: Path) -> Path:
    root = folder / "hml"
    (root / "new_joints").mkdir(parents=True, exist_ok=True)
    (root / "texts").mkdir(exist_ok=True)
    np.save(root / "new_joints" / "000001.npy", tiny_motion(8).astype(np.float32))
    (root / "texts" / "000001.txt").write_text(
        "a person walks forward#a/DET person/NOUN walk/VERB forward/ADV#0.0#0.0\n"
        "a person waves#a/DET person/NOUN wave/VERB#0.1#0.3\n")
    (root / "train.txt").write_text("000001\n")
    return root


def dance_melody_doc(frames: int = 30) -> dict:
    """A Dance-with-Melody ``skeletons.json`` of a small synthetic dance: the 23 points placed on an SMPL body
    as the loader maps them (centimetres, relative to the centre at the pelvis)."""
    from core.skeleton import SMPL22 as S
    m = tiny_motion(frames) * 100.0
    j = {n: m[:, i] for i, n in enumerate(S.joint_names)}
    x, z = np.array([5.0, 0, 0]), np.array([0, 0, 5.0])
    pts = [j["head"] - x, j["head"] + x, j["spine1"], j["right_shoulder"], j["right_elbow"],
           0.5 * (j["right_elbow"] + j["right_wrist"]), j["right_wrist"], j["right_hip"], j["right_knee"],
           j["right_ankle"], j["right_ankle"] - z, j["right_foot"], j["left_shoulder"], j["left_elbow"],
           0.5 * (j["left_elbow"] + j["left_wrist"]), j["left_wrist"], j["left_hip"], j["left_knee"],
           j["left_ankle"], j["left_ankle"] - z, j["left_foot"], j["left_wrist"] + z, j["right_wrist"] + z]
    center = j["pelvis"]
    points = np.stack(pts, axis=1) - center[:, None]
    return {"length": frames, "center": center.round(3).tolist(), "skeletons": points.round(3).tolist()}


def seed_dance_melody(folder: Path) -> Path:
    d = folder / "DANCE_W_99"
    d.mkdir(parents=True, exist_ok=True)
    (d / "skeletons.json").write_text(json.dumps(dance_melody_doc()))
    (d / "config.json").write_text(json.dumps({"start_position": 50, "end_position": 80}))
    return d


def tiny_project(n: int = 12):
    from core.project import AudioRef, HistoryEntry, ModelRef, Pin, Project
    m = tiny_motion(n)
    return Project(motion=m, fps=30.0, skeleton=SMPL22, audio=AudioRef("song.ogg", None, 4.0),
                   model=ModelRef("assets/demo_model"), seed=3, settings={"steps": 20, "sampler": "dpmpp"},
                   pins=[Pin("keyframe", 2, 4, [0, 5], m[2:4, [0, 5]].copy())], candidates=[tiny_motion(n, 1)],
                   history=[HistoryEntry(tiny_motion(n, 2), {"seed": 1}, 1.7e9, "first")], text_prompt="a spin")


def seed_project(folder: Path) -> Path:
    from core.project import save_project
    return save_project(tiny_project(), folder / "seed.mofusion", backup=False)


def seed_npz(folder: Path) -> Path:
    from core.io.npz import save_motion_npz
    return save_motion_npz(folder / "seed.npz", tiny_motion(4), 30, SMPL22, arrays={"trans": np.zeros((4, 3))},
                           prompt="a spin")


def seed_checkpoint(folder: Path) -> Path:
    from core.testing import make_tiny_checkpoint
    return make_tiny_checkpoint(folder / "ckpt", window=16)


def seed_audio(folder: Path) -> dict[str, Path]:
    import soundfile as sf
    t = np.arange(4000) / 8000.0
    y = (0.3 * np.sin(2 * np.pi * 440 * t)).astype(np.float32)
    out = {}
    for fmt, ext, subtype in (("WAV", "wav", "PCM_16"), ("FLAC", "flac", "PCM_16"), ("OGG", "ogg", "VORBIS")):
        p = folder / f"seed.{ext}"
        sf.write(p, y, 8000, format=fmt, subtype=subtype)
        out[ext] = p
    return out


def seed_beats_json(folder: Path) -> Path:
    path = folder / "song.beats.json"
    path.write_text(json.dumps({"beats_seconds": [0.5 * i for i in range(8)]}))
    return path


def seed_midi(folder: Path) -> Path:
    import mido
    mid = mido.MidiFile(ticks_per_beat=480)
    track = mido.MidiTrack()
    track.append(mido.MetaMessage("set_tempo", tempo=500000, time=0))
    for k in range(4):
        track.append(mido.Message("note_on", note=60 + k, velocity=80, time=0 if k == 0 else 240))
        track.append(mido.Message("note_off", note=60 + k, velocity=0, time=240))
    track.append(mido.MetaMessage("set_tempo", tempo=400000, time=0))
    track.append(mido.Message("note_on", note=64, velocity=80, time=480))
    track.append(mido.MetaMessage("end_of_track", time=480))
    mid.tracks.append(track)
    path = folder / "notes.mid"
    mid.save(path)
    return path


# --- zip bombs and declared sizes ------------------------------------------------------------------------
def _gf2_times(mat: list[int], vec: int) -> int:
    out, i = 0, 0
    while vec:
        if vec & 1:
            out ^= mat[i]
        vec >>= 1
        i += 1
    return out


def _gf2_square(mat: list[int]) -> list[int]:
    return [_gf2_times(mat, mat[n]) for n in range(32)]


def crc32_zeros(crc: int, n: int) -> int:
    """``zlib.crc32(b"\\0" * n, crc)`` without the bytes (zlib's crc32_combine operator, squared up)."""
    if n <= 0:
        return crc
    odd = [0xEDB88320] + [1 << k for k in range(31)]   # the operator for one zero bit
    even = _gf2_square(odd)                              # two zero bits
    odd = _gf2_square(even)                              # four zero bits
    crc ^= 0xFFFFFFFF
    while True:
        even = _gf2_square(odd)                          # apply len2 zero bits at a time
        if n & 1:
            crc = _gf2_times(even, crc)
        n >>= 1
        if not n:
            break
        odd = _gf2_square(even)
        if n & 1:
            crc = _gf2_times(odd, crc)
        n >>= 1
        if not n:
            break
    return crc ^ 0xFFFFFFFF


def deflate_zeros(prefix: bytes, n_zeros: int, chunk: int = 1 << 20) -> bytes:
    """A raw deflate stream of ``prefix`` followed by ``n_zeros`` zero bytes, built from one compressed
    block repeated (about 1 KiB per MiB of zeros), so a 13 GB member costs seconds and 13 MB."""
    c = zlib.compressobj(9, zlib.DEFLATED, -15)
    head = c.compress(prefix) + c.flush(zlib.Z_FULL_FLUSH)
    block = c.compress(b"\0" * chunk) + c.flush(zlib.Z_FULL_FLUSH)
    again = c.compress(b"\0" * chunk) + c.flush(zlib.Z_FULL_FLUSH)
    assert block == again, "a full flush must reset the compressor"
    k, rest = divmod(n_zeros, chunk)
    tail = c.compress(b"\0" * rest) + c.flush()
    return head + block * k + tail


def zip_with_member(members: list[tuple[str, bytes, int | None]]) -> bytes:
    """A zip archive (zip64 fields throughout, as numpy writes them) of ``(name, stored data, None)`` or
    ``(name, raw deflate stream, (uncompressed size, crc))`` members, written by hand so a member may be
    far larger than the bytes it takes."""
    out = io.BytesIO()
    central = []
    for name, data, deflated in members:
        nb = name.encode()
        if deflated is None:
            method, size, crc, comp = 0, len(data), zlib.crc32(data), data
        else:
            method, (size, crc), comp = 8, deflated, data
        offset = out.tell()
        extra = struct.pack("<HHQQ", 1, 16, size, len(comp))
        out.write(struct.pack("<4sHHHHHIIIHH", b"PK\x03\x04", 45, 0, method, 0, 0x21, crc, 0xFFFFFFFF,
                              0xFFFFFFFF, len(nb), len(extra)) + nb + extra)
        out.write(comp)
        cextra = struct.pack("<HHQQQ", 1, 24, size, len(comp), offset)
        central.append(struct.pack("<4sHHHHHHIIIHHHHHII", b"PK\x01\x02", 45, 45, 0, method, 0, 0x21, crc,
                                   0xFFFFFFFF, 0xFFFFFFFF, len(nb), len(cextra), 0, 0, 0, 0, 0xFFFFFFFF)
                       + nb + cextra)
    cd_at = out.tell()
    cd = b"".join(central)
    out.write(cd)
    z64_at = out.tell()
    out.write(struct.pack("<4sQHHIIQQQQ", b"PK\x06\x06", 44, 45, 45, 0, 0, len(members), len(members), len(cd),
                          cd_at))
    out.write(struct.pack("<4sIQI", b"PK\x06\x07", 0, z64_at, 1))
    out.write(struct.pack("<4sHHHHIIH", b"PK\x05\x06", 0, 0, 0xFFFF, 0xFFFF, 0xFFFFFFFF, 0xFFFFFFFF, 0))
    return out.getvalue()


def npy_header(shape: tuple, dtype: str = "<f4") -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": dtype, "fortran_order": False, "shape": tuple(shape)})
    return buf.getvalue()


def zero_bomb_npy_member(name: str, shape: tuple, dtype: str = "<f4") -> tuple[str, bytes, tuple[int, int]]:
    """A deflated ``.npy`` member of zeros, honest (sizes and CRC exact), whatever its size."""
    header = npy_header(shape, dtype)
    n = int(np.prod(shape, dtype=object)) * np.dtype(dtype).itemsize
    crc = crc32_zeros(zlib.crc32(header), n)
    return name, deflate_zeros(header, n), (len(header) + n, crc)


def project_with_arrays(project_json: bytes, arrays_npz: bytes) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        z.writestr("project.json", project_json, compress_type=zipfile.ZIP_DEFLATED)
        z.writestr("arrays.npz", arrays_npz, compress_type=zipfile.ZIP_STORED)
    return buf.getvalue()


def project_json_for(motion_frames: int, n_joints: int = 22, **changes) -> bytes:
    """A minimal project.json whose motion is the array 'motion' of ``motion_frames`` frames."""
    doc = {"format": "mofusion-project", "schema_version": 1, "id": "bomb", "saved_at": 0.0, "fps": 30.0,
           "skeleton": SMPL22.to_dict(), "seed": None, "settings": {}, "text_prompt": "", "audio": None,
           "model": None, "motion": "motion", "pins": [], "candidates": [], "history": []}
    doc.update(changes)
    return json.dumps(doc).encode()
