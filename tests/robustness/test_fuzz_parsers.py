"""Fuzzing every parser of the loading contract (issue 12): whatever the bytes, a file loads or is refused
with the format's own error type, whose message names the file; nothing else may escape.

Each test draws ``fuzzing.budget()`` mutated or generated inputs from one valid seed file (1000 in CI's second pass,
``pytest --long``; 100 in the README's test command); set ``MOFUSION_FUZZ_EXAMPLES`` for a larger, freshly random
budget.
"""
from __future__ import annotations

import io
import json
import pickle
import shutil
import zipfile

import fuzzing as F
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from core.data.aistpp import load_aistpp_motion
from core.data.asf_amc import load_asf_amc
from core.data.humanml3d import HumanML3DDataset
from core.data.loaders import MotionFormatError, load_motion
from core.data.positions_npy import load_positions_npy
from core.features import audio as audio_mod
from core.features.audio import AudioError, load_audio
from core.features.beats import read_beats_json, tempo_map_beats
from core.io.checkpoint import CheckpointError, load_checkpoint
from core.io.npz import MotionFileError, load_motion_npz
from core.project import ProjectError, load_project


def _put(p, data: bytes):
    # unlink first: truncating a file in place is slow on some disks (ext4 with discard: ~5 ms)
    p.unlink(missing_ok=True)
    p.write_bytes(data)
    return p


def _work(tmp_path, name: str, data: bytes):
    return _put(tmp_path / name, data)


# --- motion files -----------------------------------------------------------------------------------------
@F.fuzz()
@given(edits=F.mutations)
def test_bvh(tmp_path, seeds, edits):
    p = _work(tmp_path, "fuzz.bvh", F.mutate(seeds.bvh.read_bytes(), edits))
    F.expect_only(MotionFormatError, load_motion, p, names="fuzz.bvh")


@F.fuzz()
@given(edits=F.mutations, which=st.sampled_from(["asf", "amc"]))
def test_asf_amc(tmp_path, seeds, edits, which):
    asf = _work(tmp_path, "fuzz.asf", seeds.asf.read_bytes())
    amc = _work(tmp_path, "fuzz.amc", seeds.amc.read_bytes())
    target = asf if which == "asf" else amc
    _put(target, F.mutate(target.read_bytes(), edits))
    F.expect_only(MotionFormatError, load_asf_amc, asf, amc, names="fuzz.a")


@F.fuzz()
@given(how=F.json_edit)
def test_deepmimic(tmp_path, seeds, how):
    p = _work(tmp_path, "fuzz_dance.txt", F.edit_json(seeds.deepmimic.read_bytes(), how))
    F.expect_only(MotionFormatError, load_motion, p, names="fuzz_dance.txt")


def _npy_variants(seed: bytes, edits, shape, descr):
    """Byte mutations of a valid .npy, or a valid header declaring any shape and dtype over the seed's data."""
    if shape is None:
        return F.mutate(seed, edits)
    body = seed[len(F.npy_header((4, 22, 3))):]
    return F.npy_header(tuple(shape), descr) + F.mutate(body, edits[:1])


npy_shapes = st.none() | st.lists(st.integers(0, 1 << 40) | st.integers(0, 30), max_size=4)
npy_descrs = st.sampled_from(["<f4", "<f8", "<i8", "|u1", "|b1", "<c16", "|O", "<U4", "<M8[s]", "<f2"])


@F.fuzz()
@given(edits=F.mutations, shape=npy_shapes, descr=npy_descrs, names=st.none() | F.json_values)
def test_positions_npy(tmp_path, seeds, edits, shape, descr, names):
    p = _work(tmp_path, "fuzz.npy", _npy_variants(seeds.positions_npy.read_bytes(), edits, shape, descr))
    names_file = tmp_path / "joint_names.json"
    names_file.unlink(missing_ok=True)
    if names is not None:
        _put(names_file, json.dumps(names).encode())
    F.expect_only(MotionFormatError, load_positions_npy, p, source_fps=30, names=("fuzz.npy", "joint_names.json"))


_pickle_values = st.one_of(
    st.builds(lambda s: np.zeros(s, np.float32), st.lists(st.integers(0, 80), max_size=3)),
    st.integers(), st.floats(), st.text(max_size=4), st.none(), st.lists(st.floats(), max_size=5),
    st.builds(lambda n: np.zeros((n, 72), object), st.integers(0, 3)))


@F.fuzz()
@given(edits=F.mutations, key=st.sampled_from(["smpl_poses", "smpl_trans", "smpl_scaling", None]),
       value=_pickle_values, structural=st.booleans())
def test_aistpp_pickle(tmp_path, seeds, edits, key, value, structural):
    if structural:
        d = F.aistpp_dict()
        if key is None:
            d = value
        else:
            d[key] = value
        data = pickle.dumps(d, protocol=4)
    else:
        data = F.mutate(seeds.aistpp.read_bytes(), edits)
    motions = tmp_path / "motions"
    motions.mkdir(exist_ok=True)
    p = _work(motions, "gBR_sBM_cAll_d04_mBR0_ch01.pkl", data)
    F.expect_only(MotionFormatError, load_aistpp_motion, p, names=".pkl")


@F.fuzz()
@given(edits=F.mutations, which=st.sampled_from(["npy", "txt"]), shape=npy_shapes, descr=npy_descrs)
def test_humanml3d(tmp_path, seeds, edits, which, shape, descr):
    root = tmp_path / "hml"
    if not root.exists():
        shutil.copytree(seeds.humanml3d, root)
    npy, txt = root / "new_joints" / "000001.npy", root / "texts" / "000001.txt"
    npy_seed = (seeds.humanml3d / "new_joints" / "000001.npy").read_bytes()
    txt_seed = (seeds.humanml3d / "texts" / "000001.txt").read_bytes()
    _put(npy, _npy_variants(npy_seed, edits, shape, descr) if which == "npy" else npy_seed)
    _put(txt, F.mutate(txt_seed, edits) if which == "txt" else txt_seed)
    ds = HumanML3DDataset(root)
    F.expect_only(MotionFormatError, ds.load, "000001", names="000001")
    F.expect_only(MotionFormatError, ds.load_subclips, "000001", names="000001")


@F.fuzz()
@given(which=st.sampled_from(["skeletons.json", "config.json"]), how=F.json_edit, rigid=st.booleans())
def test_dance_melody(tmp_path, seeds, which, how, rigid):
    folder = tmp_path / "DANCE_W_99"
    folder.mkdir(exist_ok=True)
    small = json.dumps(F.dance_melody_doc(6)).encode()       # 6 frames: the rig fit stays fast
    _put(folder / "skeletons.json", F.edit_json(small, how) if which == "skeletons.json" else small)
    config = (seeds.dance_melody / "config.json").read_bytes()
    _put(folder / "config.json", F.edit_json(config, how) if which == "config.json" else config)
    F.expect_only(MotionFormatError, load_motion, folder, rigid=rigid, names=("skeletons.json", "config.json"))


# --- projects, autosaves, motion .npz -----------------------------------------------------------------------
def _members(archive: bytes) -> dict[str, bytes]:
    with zipfile.ZipFile(io.BytesIO(archive)) as z:
        return {n: z.read(n) for n in z.namelist()}


def _rezip(members: dict[str, bytes], stored: set[str] = frozenset()) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        for n, d in members.items():
            z.writestr(n, d, compress_type=zipfile.ZIP_STORED if n in stored else zipfile.ZIP_DEFLATED)
    return buf.getvalue()


def _project_variant(seed: bytes, how) -> bytes:
    kind, arg = how
    if kind == "bytes":
        return F.mutate(seed, arg)
    outer = _members(seed)
    if kind == "json":
        outer["project.json"] = F.edit_json(outer["project.json"], arg)
    elif kind == "arrays_bytes":
        outer["arrays.npz"] = F.mutate(outer["arrays.npz"], arg)
    else:
        inner = _members(outer["arrays.npz"])
        names = sorted(inner)
        pick, edits, frames, ndim = arg
        name = names[pick % len(names)]
        inner[name] = F.mutate(inner[name], edits) if kind == "member" else _npy_variants(
            inner[name], edits, [frames, 22, 3][:ndim], "<f4")
        outer["arrays.npz"] = _rezip(inner)
    return _rezip(outer, stored={"arrays.npz"})


project_ways = st.one_of(
    st.tuples(st.just("bytes"), F.mutations), st.tuples(st.just("json"), F.json_edit),
    st.tuples(st.just("arrays_bytes"), F.mutations),
    st.tuples(st.sampled_from(["member", "header"]),
              st.tuples(st.integers(0, 99), F.mutations, st.integers(0, 1 << 20) | st.integers(0, 40),
                        st.integers(0, 3))))


@F.fuzz()
@given(how=project_ways)
def test_project(tmp_path, seeds, how):
    p = _work(tmp_path, "fuzz.mofusion", _project_variant(seeds.project.read_bytes(), how))
    e = F.expect_only(ProjectError, load_project, p, names="fuzz.mofusion")
    assert e is None or e.__cause__ is None, f"an unnamed failure reached the catch-all: {e}"


@F.fuzz()
@given(how=project_ways)
def test_autosave_recovery(tmp_path, seeds, how):
    from core.project import AutosaveStore
    store = AutosaveStore(tmp_path / "autosave")
    _put(tmp_path / "autosave" / "abc.mofusion", _project_variant(seeds.project.read_bytes(), how))
    assert [x.id for x in store.pending()] == ["abc"]       # no lock: a crashed session's file
    e = F.expect_only(ProjectError, store.recover, "abc", names="abc.mofusion")
    assert e is None or e.__cause__ is None, f"an unnamed failure reached the catch-all: {e}"


@F.fuzz(300)
@given(lock=st.binary(max_size=64) | F.json_values.map(lambda v: json.dumps(v).encode()) | st.just(b"[" * 5000))
def test_autosave_locks_of_any_content(tmp_path, lock):
    """A damaged or hostile lock file never breaks the search for autosaves to recover."""
    from core.project import AutosaveStore
    store = AutosaveStore(tmp_path / "autosave")
    _put(tmp_path / "autosave" / "abc.mofusion", b"x")
    _put(tmp_path / "autosave" / "abc.lock", lock)
    assert [e.id for e in store.pending()] in ([], ["abc"])


@F.fuzz()
@given(how=st.sampled_from(["bytes", "member", "header", "meta"]), edits=F.mutations, pick=st.integers(0, 99),
       shape=npy_shapes, descr=npy_descrs, value=F.json_values)
def test_motion_npz(tmp_path, seeds, how, edits, pick, shape, descr, value):
    seed = seeds.npz.read_bytes()
    if how == "bytes":
        data = F.mutate(seed, edits)
    else:
        m = _members(seed)
        names = sorted(m)
        name = names[pick % len(names)]
        if how == "member":
            m[name] = F.mutate(m[name], edits)
        elif how == "header":
            m[name] = _npy_variants(m[name], edits, shape, descr)
        else:
            buf = io.BytesIO()
            np.save(buf, np.str_(json.dumps(value)))
            m[["meta.npy", "skeleton.npy"][pick % 2]] = buf.getvalue()
        data = _rezip(m)
    p = _work(tmp_path, "fuzz.npz", data)
    F.expect_only(MotionFileError, load_motion_npz, p, names="fuzz.npz")


# --- checkpoints ----------------------------------------------------------------------------------------
@F.fuzz()
@given(how=st.one_of(st.tuples(st.sampled_from(["config", "header"]), F.json_edit),
                     st.tuples(st.sampled_from(["weights", "card"]), F.mutations)))
def test_checkpoint(tmp_path, seeds, how):
    folder = tmp_path / "ckpt"
    if not folder.exists():
        shutil.copytree(seeds.checkpoint, folder)
    kind, arg = how
    files = {n: (seeds.checkpoint / n).read_bytes() for n in ("config.json", "model.safetensors", "MODEL_CARD.md")}
    if kind == "config":
        files["config.json"] = F.edit_json(files["config.json"], arg)
    elif kind == "weights":
        files["model.safetensors"] = F.mutate(files["model.safetensors"], arg)
    elif kind == "header":
        raw = files["model.safetensors"]
        n = int.from_bytes(raw[:8], "little")
        new = F.edit_json(raw[8:8 + n], arg)
        files["model.safetensors"] = len(new).to_bytes(8, "little") + new + raw[8 + n:]
    else:
        files["MODEL_CARD.md"] = F.mutate(b"# card\n", arg)
    for n, data in files.items():
        _put(folder / n, data)
    F.expect_only(CheckpointError, load_checkpoint, folder, names="ckpt")


@F.fuzz(300)
@given(path=F.json_paths, value=F.json_values)
def test_checkpoint_model_config(seeds, path, value):
    """A config whose model section is damaged builds no model, or one that fits its weights: a
    CheckpointError otherwise, never another error, never a model larger than the weights."""
    from core.io.checkpoint import build_model_checked
    from core.model import MoFusionUNet, UNetConfig
    state, config, _ = load_checkpoint(seeds.checkpoint)
    model_cfg = F.replace_in(config["model"], path, value)
    F.expect_only(CheckpointError, build_model_checked,
                  lambda: MoFusionUNet(UNetConfig.from_dict(model_cfg)), state, "ckpt", names="ckpt")


# --- audio, beats, tempo maps -------------------------------------------------------------------------------
@pytest.fixture
def no_ffmpeg(monkeypatch):
    """libsndfile's formats are fuzzed in process; ffmpeg's fallback is a subprocess per file (slow), so the
    large run covers it in test_audio_ffmpeg_fallback."""
    monkeypatch.setattr(audio_mod, "_ffmpeg_exe", lambda: None)


@F.fuzz()
@given(fmt=st.sampled_from(["wav", "flac", "ogg"]), edits=F.mutations)
def test_audio(tmp_path, seeds, no_ffmpeg, fmt, edits):
    p = _work(tmp_path, f"fuzz.{fmt}", F.mutate(seeds.audio[fmt].read_bytes(), edits))
    F.expect_only(AudioError, load_audio, p, names=f"fuzz.{fmt}")


@F.fuzz(40)
@given(fmt=st.sampled_from(["wav", "flac", "ogg"]), edits=F.mutations)
def test_audio_ffmpeg_fallback(tmp_path, seeds, fmt, edits):
    data = F.mutate(seeds.audio[fmt].read_bytes(), edits)
    p = _work(tmp_path, "fuzz.m4a", b"\0\0\0\0" + data[4:])      # an unknown container: ffmpeg's turn
    F.expect_only(AudioError, load_audio, p, names="fuzz.m4a")


@F.fuzz()
@given(how=F.json_edit)
def test_beats_json(tmp_path, seeds, how):
    p = _work(tmp_path, "fuzz.beats.json", F.edit_json(seeds.beats_json.read_bytes(), how))
    F.expect_only(AudioError, read_beats_json, p, names="fuzz.beats.json")


@F.fuzz()
@given(edits=F.mutations, duration=st.none() | st.floats(0, 4000))
def test_midi_tempo_map(tmp_path, seeds, edits, duration):
    p = _work(tmp_path, "notes.mid", F.mutate(seeds.midi.read_bytes(), edits))
    F.expect_only(AudioError, tempo_map_beats, p, duration=duration, names="notes.mid")


# --- request arguments ----------------------------------------------------------------------------------------
numbers = st.floats(allow_nan=True, allow_infinity=True) | st.integers(-(1 << 70), 1 << 70)


@F.fuzz()
@given(seconds=st.none() | numbers, start=numbers, steps=st.integers(-(1 << 40), 1 << 40), eta=numbers,
       guidance=numbers, text_guidance=numbers, seed=st.integers(-(1 << 70), 1 << 70),
       candidates=st.integers(-(1 << 40), 1 << 40), seed_frames=st.integers(-(1 << 40), 1 << 40), strength=numbers,
       text=st.none() | st.text(max_size=30) | st.just("x" * 5000), out=st.sampled_from(["a.npz", "b.bvh", "c.txt"]))
def test_cli_request_arguments(tmp_path, seconds, start, steps, eta, guidance, text_guidance, seed, candidates,
                               seed_frames, strength, text, out):
    import argparse

    from core.cli import CLIError, _check_sample_args, build_parser
    args = build_parser().parse_args(["sample", "--out", str(tmp_path / "out" / out)])   # every other default
    args = argparse.Namespace(**(vars(args) | dict(
        seconds=seconds, start=start, steps=steps, eta=eta, guidance=guidance, text_guidance=text_guidance,
        seed=seed, candidates=candidates, seed_frames=seed_frames, strength=strength, text=text)))
    F.expect_only(CLIError, _check_sample_args, args)
