"""The inputs issue 12 reported, each refused in words: quickly, in bounded memory, before any work."""
from __future__ import annotations

import tracemalloc

import fuzzing as F
import pytest

from core.cli import main

MIB = 1 << 20


@pytest.fixture(scope="module")
def tiny_checkpoint(tmp_path_factory):
    from core.testing import make_tiny_checkpoint
    return make_tiny_checkpoint(tmp_path_factory.mktemp("model") / "ckpt", window=16)


def test_project_whose_arrays_hold_a_13_gb_zero_array(tmp_path):
    """13 GB of zeros deflated to 13 MB: refused from the declared sizes; reported at 19 GB of RSS before."""
    from core.project import ProjectError, load_project
    frames = 13 * 10 ** 9 // (22 * 3 * 4)
    inner = F.zip_with_member([F.zero_bomb_npy_member("motion.npy", (frames, 22, 3))])
    path = tmp_path / "bomb.mofusion"
    path.write_bytes(F.project_with_arrays(F.project_json_for(frames), inner))
    assert 12 * MIB < path.stat().st_size < 14 * MIB
    tracemalloc.start()
    try:
        with pytest.raises(ProjectError, match=r"bomb\.mofusion: arrays\.npz declares 12\.1 GiB of uncompressed "
                                               r"data; the limit is 4\.0 GiB"):
            load_project(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 4 * MIB


def test_project_with_a_zero_array_under_the_zip_limit_but_not_a_motion(tmp_path):
    """The same bomb at 3.9 GB (under the archive limit) is refused by the one-array limit, before the frames."""
    from core.project import ProjectError, load_project
    frames = 39 * 10 ** 8 // (22 * 3 * 4)
    inner = F.zip_with_member([F.zero_bomb_npy_member("motion.npy", (frames, 22, 3))])
    path = tmp_path / "bomb.mofusion"
    path.write_bytes(F.project_with_arrays(F.project_json_for(frames), inner))
    tracemalloc.start()
    try:
        with pytest.raises(ProjectError, match=r"the array 'motion' \(the motion\) in arrays\.npz declares 3\.6 GiB; "
                                               r"the limit is 1\.0 GiB"):
            load_project(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 4 * MIB


def _deep_bvh(path, depth=3000):
    body = "ROOT J0\n{\n OFFSET 0 0 0\n CHANNELS 3 Zrotation Xrotation Yrotation\n"
    body += "".join(f"JOINT J{i}\n{{\n OFFSET 0 1 0\n CHANNELS 3 Zrotation Xrotation Yrotation\n"
                    for i in range(1, depth))
    body += "}\n" * depth
    path.write_text(f"HIERARCHY\n{body}MOTION\nFrames: 1\nFrame Time: 0.0333\n" + "0 " * 3 * depth + "\n")
    return path


def test_sample_keyframes_from_a_bvh_nested_3000_deep(tmp_path, tiny_checkpoint, capsys):
    """``mofusion sample --keyframes deep.bvh``: a message, exit status 2, no RecursionError traceback."""
    deep = _deep_bvh(tmp_path / "deep.bvh")
    rc = main(["sample", "--checkpoint", str(tiny_checkpoint), "--keyframes", str(deep), "--seconds", "1",
               "--device", "cpu", "--out", str(tmp_path / "out.npz"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2
    assert "deep.bvh, line 1026: the hierarchy is nested more than 256 joints deep (the limit)" in err
    assert "Traceback" not in err and "RecursionError" not in err


def test_a_deep_bvh_within_the_limit_loads(tmp_path):
    """Depth is limited by a number, not by Python's stack: 250 levels parse (no recursion)."""
    from core.data.bvh import parse_bvh
    bvh = parse_bvh(_deep_bvh(tmp_path / "deep250.bvh", depth=250))
    assert len(bvh.joints) == 250 and bvh.joints[-1].parent == 248


@pytest.fixture
def no_model_loading(monkeypatch):
    """A request that must be refused before any work: loading the model fails the test."""
    from core.pipeline import Pipeline

    def refuse(*a, **k):
        raise AssertionError("the model was loaded before the request was checked")
    monkeypatch.setattr(Pipeline, "from_checkpoint", classmethod(lambda cls, *a, **k: refuse()))


@pytest.mark.parametrize("argv, message", [
    (["--seconds", "1e9"], "--seconds must be more than 0 and at most 1200, got 1e+09"),
    (["--seconds", "10", "--steps", "0"], "--steps must be a whole number from 1 to 1000, got 0"),
    (["--seconds", "10", "--guidance", "nan"], "--guidance must be at least 0 and at most 20, got nan"),
    (["--seconds=-3"], "--seconds must be more than 0 and at most 1200, got -3"),
])
def test_request_arguments_are_refused_before_any_work(tmp_path, no_model_loading, capsys, argv, message):
    """--seconds 1e9 allocated 9 TiB; --steps 0 and --guidance nan were reported after the progress bar."""
    rc = main(["sample", *argv, "--out", str(tmp_path / "dance.npz")])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.strip() == f"mofusion: error: {message}"
    assert "denoising" not in err


def test_a_missing_output_folder_is_created(tmp_path, tiny_checkpoint):
    out = tmp_path / "new" / "folder" / "dance.npz"
    assert main(["sample", "--checkpoint", str(tiny_checkpoint), "--seconds", "0.5", "--steps", "2",
                 "--device", "cpu", "--out", str(out), "--quiet"]) == 0
    assert out.is_file()
