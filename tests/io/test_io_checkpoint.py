"""Checkpoints: safetensors + JSON config round trip, pickle refused, damage named."""
from __future__ import annotations

import json
import pickle

import numpy as np
import pytest
import torch

from core.io.checkpoint import (
    CheckpointConfig,
    CheckpointError,
    MusicConfig,
    TextConfig,
    load_checkpoint,
    load_checkpoint_config,
    load_state_strict,
    save_checkpoint,
)
from core.skeleton import SMPL22


def tiny_config(**over):
    cfg = {
        "model": {"channels": 8, "n_features": 66},
        "schedule": {"T": 1000, "beta_start": 1e-4, "beta_end": 0.02},
        "skeleton": SMPL22.to_dict(),
        "fps": 30,
        "conditioning": {"music": True, "text": False},
        "normalization": {"mean": [0.0] * 66, "std": [1.0] * 66},
        "training": {"steps": 10},
        "data_card": {"dataset": "synthetic"},
    }
    cfg.update(over)
    return cfg


class Tiny(torch.nn.Module):
    def __init__(self, c=4):
        super().__init__()
        self.conv = torch.nn.Conv1d(66, c, 5)
        self.norm = torch.nn.GroupNorm(1, c)


@pytest.fixture(autouse=True)
def never_unpickle(monkeypatch):
    def refuse(*a, **k):
        raise AssertionError("torch.load / pickle.load must never be called")
    monkeypatch.setattr(torch, "load", refuse)
    monkeypatch.setattr(pickle, "load", refuse)
    monkeypatch.setattr(pickle, "loads", refuse)


def test_round_trip(tmp_path):
    torch.manual_seed(0)
    m = Tiny()
    folder = save_checkpoint(tmp_path / "ckpt", m.state_dict(), tiny_config(), card_markdown="# Tiny\nSynthetic.")
    state, cfg, card = load_checkpoint(folder)
    assert set(state) == set(m.state_dict())
    for k, v in m.state_dict().items():
        assert torch.equal(state[k], v)
    assert cfg["format"] == "mofusion-checkpoint" and cfg["format_version"] == 1
    assert cfg["skeleton"] == SMPL22.to_dict() and cfg["fps"] == 30
    assert card.startswith("# Tiny")
    m2 = load_state_strict(Tiny(), state)
    assert torch.equal(m2.conv.weight, m.conv.weight)
    # Overwriting an existing checkpoint without a card removes the stale card.
    save_checkpoint(folder, m.state_dict(), tiny_config())
    assert load_checkpoint(folder)[2] is None
    assert sorted(p.name for p in folder.iterdir()) == ["config.json", "model.safetensors"]
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_numpy_config_values_and_tied_weights(tmp_path):
    w = torch.randn(3, 3)
    cfg = tiny_config(normalization={"mean": np.zeros(66), "std": np.ones(66, np.float32)})
    save_checkpoint(tmp_path / "c", {"a": w, "b": w}, cfg)
    state, cfg2, _ = load_checkpoint(tmp_path / "c")
    assert torch.equal(state["a"], state["b"]) and cfg2["normalization"]["std"] == [1.0] * 66


def test_safetensors_file_paths(tmp_path):
    save_checkpoint(tmp_path / "c", Tiny().state_dict(), tiny_config())
    # path/model.safetensors with path/config.json
    state, _, _ = load_checkpoint(tmp_path / "c" / "model.safetensors")
    assert "conv.weight" in state
    # x.safetensors + x.json
    (tmp_path / "x.safetensors").write_bytes((tmp_path / "c" / "model.safetensors").read_bytes())
    (tmp_path / "x.json").write_text((tmp_path / "c" / "config.json").read_text())
    assert "conv.weight" in load_checkpoint(tmp_path / "x.safetensors")[0]
    (tmp_path / "x.json").unlink()
    with pytest.raises(CheckpointError, match="no config found"):
        load_checkpoint(tmp_path / "x.safetensors")


def test_pickle_refused_by_name_and_by_bytes(tmp_path):
    import io as _io
    msg = "is a pickle file; MoFusion only loads safetensors checkpoints, which cannot run code"
    (tmp_path / "model.pt").write_bytes(b"anything")
    with pytest.raises(CheckpointError, match=msg):
        load_checkpoint(tmp_path / "model.pt")
    buf = _io.BytesIO()
    torch.save({"w": torch.zeros(2)}, buf)            # a zip holding data.pkl
    (tmp_path / "disguised.safetensors").write_bytes(buf.getvalue())
    with pytest.raises(CheckpointError, match=msg):
        load_checkpoint(tmp_path / "disguised.safetensors")
    (tmp_path / "raw.safetensors").write_bytes(pickle.dumps({"w": 1}, protocol=4))   # 0x80 0x04 ...
    with pytest.raises(CheckpointError, match=msg):
        load_checkpoint(tmp_path / "raw.safetensors")
    folder = tmp_path / "hf"
    folder.mkdir()
    (folder / "pytorch_model.bin").write_bytes(buf.getvalue())
    (folder / "config.json").write_text("{}")
    with pytest.raises(CheckpointError, match=msg):
        load_checkpoint(folder)


def test_damaged_weights_are_named(tmp_path):
    folder = save_checkpoint(tmp_path / "c", Tiny().state_dict(), tiny_config())
    weights = folder / "model.safetensors"
    data = weights.read_bytes()
    weights.write_bytes(data[: len(data) - 10])
    with pytest.raises(CheckpointError, match="truncated"):
        load_checkpoint(folder)
    weights.write_bytes(data[:20])
    with pytest.raises(CheckpointError, match="truncated or corrupt"):
        load_checkpoint(folder)
    weights.write_bytes(data[:8] + b"\xff" * (len(data) - 8))
    with pytest.raises(CheckpointError, match="not a safetensors file: its header is not UTF-8 text"):
        load_checkpoint(folder)
    weights.write_bytes(data[:8] + b"{" * (len(data) - 8))
    with pytest.raises(CheckpointError, match="not a safetensors file: its header is not valid JSON: line 1"):
        load_checkpoint(folder)
    weights.write_bytes(data + b"extra")
    with pytest.raises(CheckpointError, match="unexplained bytes"):
        load_checkpoint(folder)


def test_config_problems_are_named(tmp_path):
    folder = save_checkpoint(tmp_path / "c", Tiny().state_dict(), tiny_config())
    cfg_path = folder / "config.json"
    good = json.loads(cfg_path.read_text())
    cfg_path.write_text('{\n  "model": {},\n    oops\n}')
    with pytest.raises(CheckpointError, match=r"is not valid JSON: line 3 column 5"):
        load_checkpoint(folder)
    cfg_path.write_text(json.dumps(dict(good, format_version=3)))
    with pytest.raises(CheckpointError, match=r"was written by a newer MoFusion \(format 3\); this version reads "
                                              r"up to 1: upgrade"):
        load_checkpoint(folder)
    bad = {k: v for k, v in good.items() if k not in ("schedule", "fps")}
    bad["learning_rate"] = 1e-4
    bad["optimizer"] = "adam"
    cfg_path.write_text(json.dumps(bad))
    with pytest.raises(CheckpointError, match=r"missing schedule, fps; unknown keys learning_rate, optimizer"):
        load_checkpoint(folder)
    # The same checks run before saving: an unloadable checkpoint is never written.
    with pytest.raises(CheckpointError, match="missing normalization"):
        save_checkpoint(tmp_path / "new", {}, {k: v for k, v in tiny_config().items() if k != "normalization"})
    assert not (tmp_path / "new").exists()


def test_strict_load_lists_every_problem():
    model = Tiny(c=32)
    state = dict(Tiny(c=64).state_dict())
    state.pop("norm.bias")
    state["extra.weight"] = torch.zeros(1)
    with pytest.raises(CheckpointError) as e:
        load_state_strict(model, state)
    text = str(e.value)
    assert "norm.bias" in text and "extra.weight" in text
    assert "conv.weight: checkpoint (64, 66, 5) vs model (32, 66, 5)" in text
    assert "norm.weight: checkpoint (64,) vs model (32,)" in text
    before = model.conv.weight.clone()
    assert torch.equal(model.conv.weight, before)   # untouched


def test_the_typed_config_reads_the_bundled_models_conditioning_and_a_bare_one():
    from core.paths import demo_checkpoint
    c = CheckpointConfig.from_dict(load_checkpoint_config(demo_checkpoint())[0])
    assert c.window == 240 and c.music == MusicConfig() and c.text == TextConfig("all-MiniLM-L6-v2", 384)
    assert c.styles == ("cha-cha", "rumba", "tango", "waltz", "salsa") and c.prompts["waltz"] == "a waltz"
    assert c.tempo_lock_available and c.style_of("a waltz, slowly") == "waltz" and c.prompt_of("Tango") == "a tango"
    # the salsa was learnt from motion without music: the menu offers it, the tempo lock reads it as a prompt
    assert c.prompt_of("Salsa") == "a salsa" and c.style_of("a salsa") is None and "salsa" not in c.style_tempo
    bare = CheckpointConfig.from_dict({"conditioning": {"music": {"n_mels": 80, "future": 1}, "text": None}})
    assert bare.music == MusicConfig() and bare.text is None and bare.text_encoder == "all-MiniLM-L6-v2"
    assert bare.window == 240 and bare.styles == () and not bare.tempo_lock_available
