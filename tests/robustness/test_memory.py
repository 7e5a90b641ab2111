"""The memory of a refusal (issue 12): refusing a bad file never holds more than twice the file's size plus
a constant, however much the file declares.

A child process (so nothing the test process has cached is counted) pre-imports every loader, then builds
each input and measures the traced peak (``tracemalloc``: Python objects and numpy arrays) of the one call
that must refuse it. The inputs are the catalogue's declared-size bombs and large damaged files whose
problem is at their very end.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
MIB = 1 << 20
CONSTANT = 32 * MIB

# catalogue cases whose file declares far more than it holds, or that are refused from their size
BOMBS = ["project_13_gb_zero_array", "project_motion_frames_over_limit", "project_zero_array_bad_checksum",
         "project_outer_zip_bomb", "project_100000_members", "project_json_nested_deep", "npz_zero_bomb",
         "npy_declares_huge_array", "bvh_frames_declared_huge", "bvh_nested_3000_deep", "bvh_line_without_end",
         "bvh_file_too_large", "deepmimic_nested_json", "deepmimic_file_too_large", "aistpp_string_of_2_60_bytes",
         "aistpp_file_too_large", "checkpoint_header_claims_2_60", "checkpoint_tensor_of_10_12",
         "checkpoint_header_too_large", "audio_two_hours", "midi_tempo_of_one_microsecond", "midi_too_large",
         "beats_json_too_large", "amc_duration_huge", "dance_melody_file_too_large", "dance_melody_nested"]


# --- large files damaged at their end (built in the child) ---------------------------------------------
def large_bvh(folder: Path):
    from core.data.loaders import load_motion
    joints = "".join(f" JOINT J{i}\n {{\n  OFFSET 0 1 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n }}\n"
                     for i in range(30))
    hierarchy = ("HIERARCHY\nROOT R\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation "
                 f"Xrotation Yrotation\n{joints}}}\n")
    line = " ".join(f"{v:.5f}" for v in np.linspace(-90, 90, 96)) + "\n"
    n = (12 * MIB) // len(line)
    p = folder / "large.bvh"
    p.write_text(hierarchy + f"MOTION\nFrames: {n + 1}\nFrame Time: 0.00833\n" + line * n + line.replace("90", "9x", 1))
    return lambda: load_motion(p)


def large_amc(folder: Path):
    import fuzzing as F

    from core.data.asf_amc import load_asf_amc
    asf = folder / "large.asf"
    asf.write_text(F.asf_text())
    block = "".join(f"{name} 1.5 -2.25 3.125\n" for name, _, _ in F._ASF_BONES) + "root 0 17 0 0 0 0\n"
    n = (8 * MIB) // (len(block) + 8)
    amc = folder / "large.amc"
    amc.write_text("".join(f"{f}\n{block}" for f in range(1, n + 1)) + f"{n + 1}\n" + block.replace("1.5", "nan", 1))
    return lambda: load_asf_amc(asf, amc)


def large_npy(folder: Path):
    from core.data.positions_npy import load_positions_npy
    a = np.random.default_rng(0).normal(size=(40_000, 22, 3)).astype(np.float32)
    a[-1, -1, -1] = np.nan
    p = folder / "large.npy"
    np.save(p, a)
    return lambda: load_positions_npy(p, source_fps=30)


def large_deepmimic(folder: Path):
    from core.data.deepmimic import load_deepmimic
    frames = np.random.default_rng(0).normal(size=(8_000, 44)).round(6).tolist()
    frames[-1][-1] = "x"
    p = folder / "large_dance.txt"
    p.write_text(json.dumps({"Loop": "wrap", "Frames": frames}))
    return lambda: load_deepmimic(p)


def large_dance_melody(folder: Path):
    import fuzzing as F

    from core.data.loaders import load_motion
    doc = F.dance_melody_doc(2000)       # an 80 s dance, short numbers: 1.3 MB
    doc["skeletons"][-1][-1][-1] = "x"
    d = folder / "DANCE_W_98"
    d.mkdir()
    (d / "skeletons.json").write_text(json.dumps(doc))
    return lambda: load_motion(d)


def large_project(folder: Path):
    import io
    import zipfile

    import fuzzing as F

    from core.project import load_project
    rng = np.random.default_rng(0)
    motion = rng.normal(size=(25_000, 22, 3)).astype(np.float32)
    bad = rng.normal(size=(25_000, 22, 3)).astype(np.float32)
    bad[-1, -1, -1] = np.inf
    buf = io.BytesIO()
    np.savez(buf, motion=motion, candidate_0=bad)
    doc = F.project_json_for(25_000, candidates=["candidate_0"])
    p = folder / "large.mofusion"
    p.write_bytes(F.project_with_arrays(doc, buf.getvalue()))
    assert zipfile.is_zipfile(p)
    return lambda: load_project(p)


def large_npz(folder: Path):
    import zipfile

    from core.io.npz import load_motion_npz, save_motion_npz
    from core.skeleton import SMPL22
    a = np.random.default_rng(0).normal(size=(40_000, 22, 3)).astype(np.float32)
    p = save_motion_npz(folder / "large.npz", a, 30, SMPL22)
    with zipfile.ZipFile(p) as z:
        members = {n: z.read(n) for n in z.namelist()}
    import io
    a[-1, -1, -1] = np.nan
    buf = io.BytesIO()
    np.save(buf, a)
    members["positions.npy"] = buf.getvalue()
    with zipfile.ZipFile(p, "w") as z:
        for n, d in members.items():
            z.writestr(n, d)
    return lambda: load_motion_npz(p)


def large_wav(folder: Path):
    import soundfile as sf

    from core.features.audio import load_audio
    y = np.random.default_rng(0).uniform(-0.5, 0.5, 2_500_000).astype(np.float32)
    y[-10] = np.nan
    p = folder / "large.wav"
    sf.write(p, y, 44100, subtype="FLOAT")
    return lambda: load_audio(p)


LARGE = {"bvh_12_mb_bad_last_line": large_bvh, "amc_8_mb_nan_in_last_frame": large_amc,
         "npy_10_mb_nan_at_the_end": large_npy, "deepmimic_3_mb_text_in_last_frame": large_deepmimic,
         "project_13_mb_inf_in_last_candidate": large_project, "npz_10_mb_nan_at_the_end": large_npz,
         "wav_10_mb_nan_near_the_end": large_wav, "dance_melody_1_mb_text_in_last_frame": large_dance_melody}

CHILD = textwrap.dedent("""
    import json, sys, tracemalloc
    from pathlib import Path
    sys.path[:0] = [sys.argv[1], sys.argv[2]]
    import catalogue as C, test_memory as M
    # every module a loader imports lazily, imported first: the measure is the refusal, not an import
    import mido, soundfile, soxr, safetensors.torch, core.data.loaders, core.data.bvh, core.data.asf_amc
    import core.data.deepmimic, core.data.positions_npy, core.data.aistpp, core.data.humanml3d
    import core.project, core.io.npz, core.io.checkpoint, core.features.audio, core.features.beats, core.model
    import core.data.dance_melody, core.rig
    root = Path(sys.argv[3])
    cases = {c.name: (lambda c: lambda folder: c.build(folder)[0])(c) for c in C.CASES if c.name in M.BOMBS}
    cases.update(M.LARGE)
    out = {}
    for name, build in cases.items():
        folder = root / name
        folder.mkdir(parents=True)
        call = build(folder)
        size = sum(p.stat().st_size for p in folder.rglob("*") if p.is_file())
        tracemalloc.start()
        try:
            call()
            error = None
        except Exception as e:
            error = type(e).__name__ + ": " + str(e)[:200]
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        out[name] = [size, peak, error]
        for p in sorted(folder.rglob("*"), reverse=True):
            p.unlink() if p.is_file() else p.rmdir()
    print(json.dumps(out))
""")


def measure(tmp_path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""),
               MOFUSION_THREADS="1")
    done = subprocess.run([sys.executable, "-c", CHILD, str(HERE), str(REPO), str(tmp_path)], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.long          # large files traced in a child: CI's second pass (pytest --long)
def test_refusals_hold_at_most_twice_the_file_plus_a_constant(tmp_path):
    results = measure(tmp_path)
    assert set(results) == set(BOMBS) | set(LARGE)
    over = {name: (size, peak) for name, (size, peak, _) in results.items() if peak > 2 * size + CONSTANT}
    accepted = {name: size for name, (size, _, error) in results.items() if error is None}
    assert not accepted, f"bad inputs were accepted: {accepted}"
    assert not over, f"refusals above 2 x size + 32 MiB (size, peak bytes): {over}"
    # the large damaged files are refused by their own loaders' error types, after reading them
    for name in LARGE:
        assert results[name][2].split(":")[0] in ("MotionFormatError", "ProjectError", "MotionFileError",
                                                  "AudioError"), results[name]


if __name__ == "__main__":      # the table of measured peaks (python tests/robustness/test_memory.py)
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        results = measure(Path(d))
    print("| input | file | traced peak of the refusal | peak / file |\n|---|---|---|---|")
    for name, (size, peak, _) in results.items():
        print(f"| `{name}` | {size / MIB:.2f} MiB | {peak / MIB:.2f} MiB | {peak / max(size, 1):.2f} |")
