"""The engine end to end: a checkpoint opens, samples deterministically, edits keep pins exact, the CLI works."""
from __future__ import annotations

import numpy as np
import pytest

from core.cli import main
from core.diffusion import Constraint
from core.io.npz import load_motion_npz
from core.pipeline import Pipeline
from core.testing import make_tiny_checkpoint, rest_pose


@pytest.fixture(scope="module")
def ckpt(tmp_path_factory):
    return make_tiny_checkpoint(tmp_path_factory.mktemp("ckpt") / "tiny")


@pytest.fixture(scope="module")
def pipe(ckpt):
    return Pipeline.from_checkpoint(ckpt, device="cpu")


def _mel(n_frames):
    rng = np.random.default_rng(0)
    return (rng.standard_normal((int(np.ceil(n_frames * 31.25 / 30)), 80)) * 10 - 40).astype(np.float32)


def test_same_seed_same_motion_other_seed_differs(pipe):
    def r(seed):
        return pipe.sample(pipe.request(40, seed=seed, steps=4, sampler="dpmpp")).positions
    a, b, c = r(3), r(3), r(4)
    assert a.shape == (1, 40, 22, 3)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 1e-3


def test_stream_previews_every_step_and_returns_result(pipe):
    req = pipe.request(32, steps=5, sampler="ddim", candidates=2)
    req.music = _mel(32)
    gen = pipe.stream(req)
    steps = []
    while True:
        try:
            steps.append(next(gen))
        except StopIteration as stop:
            result = stop.value
            break
    assert [s.index for s in steps] == list(range(5))
    assert steps[-1].preview.shape == (2, 32, 22, 3)
    assert result.positions.shape == (2, 32, 22, 3)


def test_keyframes_stay_exact_through_the_pipeline(pipe):
    ref = np.repeat(rest_pose()[None], 48, axis=0)
    ref[:, :, 0] += np.linspace(0, 1, 48)[:, None]           # walk 1 m along x
    frames = [0, 20, 47]
    req = pipe.request(48, steps=6, constraint=Constraint.keyframes(ref, frames))
    out = pipe.sample(req).positions[0]
    assert np.abs(out[frames] - ref[frames]).max() < 1e-5


def test_long_request_goes_window_by_window(pipe):
    n = int(pipe.window * 2.5)
    seen = []
    out = pipe.sample(pipe.request(n, steps=2), progress=lambda s: seen.append(s))
    assert out.positions.shape == (1, n, 22, 3)
    assert len({getattr(s, "window", 0) for s in seen}) >= 2


def test_cli_sample_npz_bvh_keyframes_and_seed_motion(ckpt, tmp_path, capsys):
    out = tmp_path / "dance.npz"
    assert main(["sample", "--checkpoint", str(ckpt), "--seconds", "1.5", "--steps", "3", "--seed", "1",
                 "--candidates", "2", "--quiet", "--out", str(out)]) == 0
    pos0, fps, skel, meta = load_motion_npz(tmp_path / "dance_0.npz")
    assert pos0.shape == (45, 22, 3) and fps == 30 and meta["seed"] == 1
    assert (tmp_path / "dance_1.npz").exists()

    assert main(["sample", "--checkpoint", str(ckpt), "--seconds", "1.5", "--steps", "3", "--quiet",
                 "--keyframes", str(tmp_path / "dance_0.npz"), "--keyframe-frames", "0,15,44",
                 "--out", str(tmp_path / "inb.npz")]) == 0
    inb = load_motion_npz(tmp_path / "inb.npz")[0]
    assert np.abs(inb[[0, 15, 44]] - pos0[[0, 15, 44]]).max() < 1e-5

    assert main(["sample", "--checkpoint", str(ckpt), "--seconds", "1.5", "--steps", "3", "--quiet",
                 "--seed-motion", str(tmp_path / "dance_0.npz"), "--seed-frames", "10",
                 "--out", str(tmp_path / "fc.bvh")]) == 0
    text = (tmp_path / "fc.bvh").read_text()
    assert text.startswith("HIERARCHY") and "Frames: 45" in text


def test_cli_errors_are_named_not_tracebacks(ckpt, tmp_path, capsys):
    assert main(["sample", "--checkpoint", str(tmp_path / "nope"), "--seconds", "1", "--out", "x.npz"]) == 2
    assert "nope" in capsys.readouterr().err
    assert main(["sample", "--checkpoint", str(ckpt), "--seconds", "1", "--keyframes", str(tmp_path / "missing.npz"),
                 "--out", str(tmp_path / "x.npz")]) == 2
    assert "missing.npz" in capsys.readouterr().err
    bad = tmp_path / "x.wav"
    bad.write_text("not audio")
    assert main(["sample", "--checkpoint", str(ckpt), "--audio", str(bad), "--seconds", "1",
                 "--out", str(tmp_path / "y.npz")]) == 2
    assert "x.wav" in capsys.readouterr().err
    # tempo lock is the default where it can run; asked for where it cannot, it is refused by name
    assert main(["sample", "--checkpoint", str(ckpt), "--seconds", "1", "--tempo-lock",
                 "--out", str(tmp_path / "z.npz")]) == 2
    assert "--tempo-lock needs --audio" in capsys.readouterr().err


def test_cli_info_prints_config(ckpt, capsys):
    assert main(["info", "--checkpoint", str(ckpt), "--card"]) == 0
    out = capsys.readouterr().out
    assert '"skeleton": "smpl22"' in out and "Tiny test model" in out


def test_a_checkpoint_with_every_model_option_samples_edits_and_captures(tmp_path):
    """pin_input, music_locality and eps_skip travel in the checkpoint and run through the pipeline: keyframes
    exact, long requests windowed, attention captured (with the locality bias)."""
    path = make_tiny_checkpoint(tmp_path / "all", pin_input=True, music_locality=True, eps_skip=True)
    p = Pipeline.from_checkpoint(path, device="cpu")
    assert p.ucfg.pin_input and p.ucfg.music_locality and p.ucfg.eps_skip
    ref = np.repeat(rest_pose()[None], 48, axis=0)
    ref[:, :, 0] += np.linspace(0, 1, 48)[:, None]
    frames = [0, 20, 47]
    req = p.request(48, steps=6, constraint=Constraint.keyframes(ref, frames), capture_attention=True)
    req.music = _mel(48)
    steps = []
    gen = p.stream(req)
    while True:
        try:
            steps.append(next(gen))
        except StopIteration as stop:
            out = stop.value.positions[0]
            break
    assert np.isfinite(out).all() and np.abs(out[frames] - ref[frames]).max() < 1e-5
    assert steps[-1].attention is not None and steps[-1].attention.music_attention().shape[0] == 48
    long = p.sample(p.request(int(p.window * 2.5), steps=2)).positions
    assert long.shape == (1, int(p.window * 2.5), 22, 3) and np.isfinite(long).all()


def test_cli_npz_and_bvh_of_one_request_are_one_dance(tmp_path, capsys):
    """The bundled model's dance written as NPZ and as BVH (read back by bvhio's own forward kinematics): the same
    positions, the rig the editor shows, and the line that says what the rig cost and whether it is a person."""
    pytest.importorskip("bvhio")
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "io"))
    from test_io_bvh import bvhio_world_positions
    args = ["sample", "--seconds", "3", "--seed", "4"]
    assert main(args + ["--out", str(tmp_path / "d.npz")]) == 0
    said = capsys.readouterr().out
    assert main(args + ["--quiet", "--out", str(tmp_path / "d.bvh")]) == 0
    npz, _, skeleton, meta = load_motion_npz(tmp_path / "d.npz")
    bvh = bvhio_world_positions(tmp_path / "d.bvh", skeleton)
    assert bvh.shape == npz.shape and np.abs(bvh - npz).max() < 1e-3
    assert meta["rig_error_max_m"] >= meta["rig_error_mean_m"] > 0
    assert "on the rig: fit error mean" in said and "candidate 0: plausible" in said
