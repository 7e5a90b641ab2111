"""Start-up costs only what a command uses: ``--help`` and ``info`` import no torch, a song's beats are tracked
only when read, and a checkpoint's config can be read without its tensors."""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from core.cli import main
from core.io.checkpoint import CheckpointError, load_checkpoint, load_checkpoint_config
from core.pipeline import MusicCondition, Pipeline, song_beats
from core.testing import make_tiny_checkpoint

HEAVY = ("torch", "diffusers", "transformers", "librosa", "scipy", "numba")


@pytest.fixture(scope="module")
def ckpt(tmp_path_factory):
    return make_tiny_checkpoint(tmp_path_factory.mktemp("ckpt") / "tiny")


def _imported_after(args: list[str]) -> list[str]:
    code = (f"import sys; from core.cli import main; rc = main({args!r}); "
            f"print(rc, sorted(m for m in {HEAVY!r} if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         env={**os.environ, "MOFUSION_THREADS": "1"})
    assert out.returncode == 0, out.stderr[-2000:]
    rc, _, mods = out.stdout.strip().splitlines()[-1].partition(" ")
    assert rc == "0"
    return eval(mods)


def test_info_imports_no_heavy_module(ckpt):
    assert _imported_after(["info", "--checkpoint", str(ckpt)]) == []


def test_help_imports_no_heavy_module():
    code = ("import sys\nfrom core.cli import build_parser\ntry:\n    build_parser().parse_args(['--help'])\n"
            "except SystemExit:\n    pass\n"
            f"print(sorted(m for m in {HEAVY + ('numpy',)!r} if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip().splitlines()[-1] == "[]"


def test_config_without_tensors_matches_the_full_load_and_checks_the_weights(ckpt, tmp_path):
    config, card = load_checkpoint_config(ckpt)
    _, full_config, full_card = load_checkpoint(ckpt)
    assert config == full_config and card == full_card
    broken = tmp_path / "broken"
    broken.mkdir()
    for f in ckpt.iterdir():
        data = f.read_bytes()
        (broken / f.name).write_bytes(data[:-10] if f.suffix == ".safetensors" else data)
    with pytest.raises(CheckpointError, match="truncated|corrupt"):
        load_checkpoint_config(broken)
    assert main(["info", "--checkpoint", str(broken)]) == 2


def _clip(tmp_path):
    import soundfile as sf

    from core.features import load_audio
    sr = 16000
    t = np.arange(4 * sr) / sr
    y = (np.sin(2 * np.pi * 220 * t) * (np.sin(2 * np.pi * 2 * t) > 0.6)).astype(np.float32) * 0.5  # 120 bpm pulses
    sf.write(tmp_path / "pulses.wav", y, sr)
    return load_audio(tmp_path / "pulses.wav")


def test_beats_are_tracked_when_first_read(ckpt, tmp_path, monkeypatch):
    import core.pipeline as pipeline_mod
    clip = _clip(tmp_path)
    calls = []
    real = pipeline_mod.song_beats
    monkeypatch.setattr(pipeline_mod, "song_beats", lambda c, style=None: calls.append(c) or real(c, style))
    music = Pipeline.from_checkpoint(ckpt, device="cpu").music_condition(clip)
    assert calls == [] and music.mel.shape[1] == 80
    repr(music)                                   # printing does not track either
    assert calls == []
    beats = music.beats
    assert len(calls) == 1 and music.beats is beats         # once
    np.testing.assert_array_equal(beats, song_beats(clip))
    assert beats.dtype == np.float64 and beats.size > 0


def test_given_beats_are_kept_and_missing_ones_need_a_clip():
    mel = np.zeros((10, 80), np.float32)
    assert MusicCondition(mel, [0.5, 1.0], 1.0).beats.tolist() == [0.5, 1.0]
    with pytest.raises(ValueError, match="clip"):
        _ = MusicCondition(mel, None, 1.0).beats


def test_sample_from_the_command_line_leaves_early_with_its_exit_code(ckpt, tmp_path):
    """`sample` skips the interpreter's teardown: the file is complete and the exit status is kept."""
    out = tmp_path / "d.npz"
    base = [sys.executable, "-m", "core.cli", "sample", "--checkpoint", str(ckpt), "--seconds", "1",
            "--steps", "2"]
    env = {**os.environ, "MOFUSION_THREADS": "1"}
    ok = subprocess.run(base + ["--out", str(out)], capture_output=True, text=True, timeout=300, env=env)
    assert ok.returncode == 0, ok.stderr[-2000:]
    assert "frames in" in ok.stdout                  # printed output is flushed before leaving
    from core.io.npz import load_motion_npz
    assert load_motion_npz(out)[0].shape[-2:] == (22, 3)
    bad = subprocess.run(base + ["--out", str(tmp_path / "d.txt")], capture_output=True, text=True,
                         timeout=300, env=env)
    assert bad.returncode == 2 and "npz" in bad.stderr
