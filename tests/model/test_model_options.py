"""The options the retrained demo model uses: x0 prediction, the pins' interpolation as input, banded music attention."""
from __future__ import annotations

import pytest
import torch

from core.diffusion import LossConfig, NoiseSchedule
from core.diffusion.losses import loss_breakdown
from core.model import MoFusionUNet, UNetConfig
from core.model.attention import TransformerBlock
from core.model.config import ModelConfigError
from core.model.unet import interpolate_pins

KW = dict(n_features=6, base_channels=8, channel_mults=(1, 2, 2, 2), time_embed_dim=16, context_dim=16,
          n_heads=4, ff_mult=1, dropout=0.0, music_dim=4, text_dim=5, max_text_tokens=8)


def _inputs(n=90, seed=1, b=1):
    g = torch.Generator().manual_seed(seed)
    la = round(n * 31.25 / 30)
    return (torch.randn(b, 6, n, generator=g), torch.tensor([300] * b), torch.randn(b, la, 4, generator=g),
            torch.randn(b, 3, 5, generator=g), torch.ones(b, 3, dtype=torch.bool))


# --- pins' interpolation ------------------------------------------------------------------------------------
def test_interpolate_pins_joins_pins_linearly_and_holds_the_ends():
    v = torch.zeros(1, 3, 8)
    m = torch.zeros(1, 3, 8, dtype=torch.bool)
    v[0, 0, 2], v[0, 0, 6] = 1.0, 3.0
    m[0, 0, [2, 6]] = True
    v[0, 1, 5], m[0, 1, 5] = -2.0, True           # one pin: held flat everywhere
    out = interpolate_pins(v, m)
    torch.testing.assert_close(out[0, 0], torch.tensor([1.0, 1.0, 1.0, 1.5, 2.0, 2.5, 3.0, 3.0]))
    torch.testing.assert_close(out[0, 1], torch.full((8,), -2.0))
    assert (out[0, 2] == 0).all()                  # no pins on the channel: zero


def test_pin_interp_model_reads_the_interpolation():
    torch.manual_seed(0)
    model = MoFusionUNet(UNetConfig(**KW, pin_input=True, pin_interp=True)).eval()
    assert model.pin_conv.in_channels == 3 * 6
    torch.nn.init.normal_(model.pin_conv.weight, std=0.3)
    x, t, music, text, mask = _inputs()
    vals = torch.randn(1, 6, 90)
    pins = torch.zeros(1, 6, 90, dtype=torch.bool)
    pins[..., ::30] = True
    with torch.no_grad():
        a = model(x, t, music, text, mask, pin_values=vals, pin_mask=pins)
        b = model(x, t, music, text, mask, pin_values=vals.masked_fill(~pins, 9.0), pin_mask=pins)
        c = model(x, t, music, text, mask, pin_values=vals * 2, pin_mask=pins)
    torch.testing.assert_close(a, b)              # free entries are ignored, the interpolation uses pins only
    assert (a - c).abs().max() > 1e-3


def test_config_refuses_inconsistent_options():
    with pytest.raises(ModelConfigError, match="pin_interp needs pin_input"):
        UNetConfig(**KW, pin_interp=True)
    with pytest.raises(ModelConfigError, match="prediction 'x0' switch it off"):
        UNetConfig(**KW, prediction="x0", eps_skip=True)
    with pytest.raises(ModelConfigError, match="prediction must be 'eps' or 'x0'"):
        UNetConfig(**KW, prediction="v")
    with pytest.raises(ModelConfigError, match="music_band_s"):
        UNetConfig(**KW, music_band_s=-1.0)


# --- x0 prediction ------------------------------------------------------------------------------------------
def test_x0_model_returns_the_noise_its_m0_implies():
    schedule = NoiseSchedule()
    torch.manual_seed(0)
    model = MoFusionUNet(UNetConfig(**KW, prediction="x0")).eval()
    model.set_noise_schedule(schedule.alphas_cumprod)
    last = model.out[-1]
    torch.nn.init.zeros_(last.weight)
    with torch.no_grad():
        last.bias.copy_(torch.arange(6.0))          # the network says M0_hat = 0, 1, ..., 5 per channel
    x, _, music, text, mask = _inputs(b=3)
    t = torch.tensor([0, 400, 999])
    with torch.no_grad():
        eps = model(x, t, music, text, mask)
    x0_hat = schedule.predict_x0(x, t, eps)
    torch.testing.assert_close(x0_hat, torch.arange(6.0)[None, :, None].expand_as(x0_hat), atol=2e-4, rtol=0)


def test_x0_denoising_term_is_the_error_of_m0_hat():
    from core.motion_repr import Normalizer
    from core.skeleton import SMPL22
    schedule = NoiseSchedule()
    norm = Normalizer(torch.zeros(66).numpy(), torch.ones(66).numpy())
    g = torch.Generator().manual_seed(0)
    x0, eps, eps_hat = (torch.randn(2, 66, 16, generator=g) for _ in range(3))
    t = torch.tensor([10, 900])
    x_t = schedule.q_sample(x0, t, eps)
    pos = norm.denormalize(x0.transpose(1, 2)).reshape(2, 16, 22, 3)
    from core.motion_repr import features_to_positions
    pos = features_to_positions(norm.denormalize(x0.transpose(1, 2)))
    terms = loss_breakdown(eps, eps_hat, x_t, t, pos, schedule, norm, SMPL22, LossConfig(), "x0", x0=x0)
    x0_hat = schedule.predict_x0(x_t, t, eps_hat)
    torch.testing.assert_close(terms["da"], (x0_hat - x0).pow(2).flatten(1).mean(1))
    eps_terms = loss_breakdown(eps, eps_hat, x_t, t, pos, schedule, norm, SMPL22, LossConfig(), "eps")
    torch.testing.assert_close(eps_terms["da"], (eps_hat - eps).pow(2).flatten(1).mean(1))


# --- banded music attention ---------------------------------------------------------------------------------
def test_band_hides_music_keys_beyond_it():
    block = TransformerBlock(16, 16, 4, 1, 0.0, music_locality=True, music_band_s=1.0)
    q = torch.tensor([0.0, 3.0])
    keys = torch.tensor([float("nan"), 0.0, 0.9, 1.5, 3.0])
    bias = block.music_bias(q, keys)
    assert torch.isfinite(bias[:, 0, :3]).all() and torch.isinf(bias[:, 0, 3:]).all()
    assert torch.isinf(bias[:, 1, 1:3]).all() and torch.isfinite(bias[:, 1, [0, 4]]).all()
    assert torch.isinf(TransformerBlock(16, 16, 4, 1, 0.0, music_band_s=1.0).music_bias(q, keys)[0, 0, 3])


def test_banded_chunks_equal_the_dense_band_and_capture_shows_no_weight_beyond_it(monkeypatch):
    torch.manual_seed(0)
    model = MoFusionUNet(UNetConfig(**KW, music_locality=True, music_band_s=0.5)).eval()
    x, t, music, text, mask = _inputs(n=300, b=2)
    with torch.no_grad():
        dense = model(x, t, music, text, mask)
        _, cap = model(x, t, music, text, mask, capture_attention=True)
        monkeypatch.setattr(TransformerBlock, "BAND_DENSE_MAX", 0)
        monkeypatch.setattr(TransformerBlock, "BAND_CHUNK", 37)
        chunked = model(x, t, music, text, mask)
        cache = {}
        cached = [model(x, t, music, text, mask, cache=cache) for _ in range(2)]
        # the next step of the run: new x_t, the chunks' keys, values and masks from the run's first step
        x2, t2 = torch.randn_like(x), t // 2
        cached_next = model(x2, t2, music, text, mask, cache=cache)
        monkeypatch.setattr(TransformerBlock, "BAND_DENSE_MAX", 1 << 30)
        dense_next = model(x2, t2, music, text, mask)
    torch.testing.assert_close(chunked, dense, atol=2e-5, rtol=1e-4)
    torch.testing.assert_close(cached[1], dense, atol=2e-5, rtol=1e-4)
    torch.testing.assert_close(cached_next, dense_next, atol=2e-5, rtol=1e-4)
    assert any(k[0] == "band" for k in cache["kv"] if isinstance(k, tuple))
    w = cap.music_attention("down0", head=0)        # (motion frames, music frames)
    import numpy as np
    dist = np.abs(np.arange(w.shape[0])[:, None] / 30.0 - np.arange(w.shape[1])[None] / 31.25)
    assert w[dist > 0.5 + 1e-6].max() == 0 and w[dist < 0.4].min() > 0


def test_velocity_term_sees_jitter_that_the_position_term_barely_sees():
    from core.diffusion.losses import loss_reconstruction, loss_velocity
    truth = torch.zeros(1, 10, 22, 3)
    truth[:, :, :, 0] = torch.arange(10.0)[None, :, None] * 0.01        # 1 cm per frame
    jitter = truth.clone()
    jitter[:, ::2, :, 0] += 0.005                                        # +-0.5 cm zig-zag
    assert loss_velocity(truth, truth).item() == 0.0
    assert loss_velocity(jitter, truth).item() == pytest.approx(0.005 ** 2 / 3, rel=1e-5)      # x of 3 axes
    assert loss_reconstruction(jitter, truth).item() == pytest.approx(0.005 ** 2 / 3 / 2, rel=1e-5)
    assert loss_velocity(truth[:, :1], truth[:, :1]).shape == (1,)
