"""The in-betweener network and its files: an untrained one is exactly the Hermite curve, pins come back as
given, the gap features say where a frame lies between its keys, and a broken file is named."""
from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from core.io.checkpoint import CheckpointError
from core.io.inbetweener_file import inbetweener_paths, load_inbetweener, save_inbetweener
from core.model.config import ModelConfigError, ModelInputError
from core.model.inbetweener import GAP_SCALE, Inbetweener, InbetweenerConfig, gap_phase
from core.model.unet import hermite_pins
from core.motion_repr import Normalizer


def _pins(seed=0, n=40):
    g = torch.Generator().manual_seed(seed)
    x = torch.randn(2, 66, n, generator=g)
    mask = torch.zeros(2, 66, n, dtype=torch.bool)
    mask[..., ::10] = True
    mask[..., -1] = True
    return x, mask


def test_an_untrained_inbetweener_is_the_hermite_curve_and_keeps_its_pins():
    net = Inbetweener(InbetweenerConfig(n_features=66, width=16, dilations=(1, 2)))
    x, mask = _pins()
    out = net(torch.where(mask, x, 0.0), mask)
    torch.testing.assert_close(out, hermite_pins(torch.where(mask, x, 0.0), mask))
    with torch.no_grad():
        net.out[-1].bias.fill_(0.3)                    # a trained residual moves the free frames, never the pins
    out = net(torch.where(mask, x, 0.0), mask)
    torch.testing.assert_close(out[mask], x[mask])
    assert (out[~mask] - hermite_pins(torch.where(mask, x, 0.0), mask)[~mask]).abs().min() > 0.29


def test_gap_phase_says_where_a_frame_lies_between_its_keys():
    m = torch.zeros(1, 1, 11, dtype=torch.bool)
    m[..., 2] = m[..., 6] = True
    g = gap_phase(m)[0, :, :]
    phase, length = g[0], g[1] * GAP_SCALE
    assert phase[3].item() == pytest.approx(0.25) and phase[5].item() == pytest.approx(0.75)
    assert length[4].item() == pytest.approx(4.0) and length[2].item() == 0.0 and length[6].item() == 0.0
    assert phase[0].item() == 0.0 and phase[10].item() == 1.0          # before the first / after the last key
    assert length[0].item() == pytest.approx(2.0) and length[10].item() == pytest.approx(4.0)
    assert gap_phase(torch.zeros(1, 1, 5, dtype=torch.bool)).abs().sum() == 0     # no pins: nothing


def test_bad_configs_and_inputs_are_named():
    with pytest.raises(ModelConfigError, match="kernel_size must be odd"):
        InbetweenerConfig(n_features=66, kernel_size=4)
    with pytest.raises(ModelConfigError, match="unknown in-betweener option"):
        InbetweenerConfig.from_dict({"n_features": 66, "widht": 8})
    net = Inbetweener(InbetweenerConfig(n_features=66, width=8, dilations=(1,)))
    with pytest.raises(ModelInputError, match="pin_values must be"):
        net(torch.zeros(1, 60, 8), torch.zeros(1, 60, 8, dtype=torch.bool))


def _saved(folder):
    cfg = InbetweenerConfig(n_features=66, width=8, dilations=(1, 2))
    net = Inbetweener(cfg)
    norm = Normalizer(np.zeros(66), np.ones(66))
    save_inbetweener(folder, net.state_dict(), {"model": cfg.to_dict(), "normalization": norm.to_dict(), "fps": 30.0})
    return net


def test_the_files_round_trip_and_broken_ones_are_named(tmp_path):
    net = _saved(tmp_path)
    loaded, norm, config = load_inbetweener(tmp_path)
    for a, b in zip(net.state_dict().values(), loaded.state_dict().values(), strict=True):
        torch.testing.assert_close(a, b)
    assert not loaded.training and config["format"] == "mofusion-inbetweener" and norm.n_features == 66
    w, c = inbetweener_paths(tmp_path)
    c.write_text("{not json")
    with pytest.raises(CheckpointError, match="inbetweener.json is not valid JSON"):
        load_inbetweener(tmp_path)
    c.write_text(json.dumps({"format": "mofusion-inbetweener", "format_version": 9}))
    with pytest.raises(CheckpointError, match="newer MoFusion"):
        load_inbetweener(tmp_path)
    _saved(tmp_path)
    w.write_bytes(w.read_bytes()[:50])
    with pytest.raises(CheckpointError, match="inbetweener.safetensors is corrupt"):
        load_inbetweener(tmp_path)
