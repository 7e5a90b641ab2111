"""``pin_input`` models read the pins (known values and their mask) beside ``x_t``."""
from __future__ import annotations

import pytest
import torch

from core.model import ModelInputError, MoFusionUNet, UNetConfig

KW = dict(n_features=66, base_channels=8, channel_mults=(1, 1, 2, 2), time_embed_dim=16, context_dim=16,
          n_heads=2, dropout=0.0, music_dim=0, text_dim=0)


def _pair():
    torch.manual_seed(0)
    plain = MoFusionUNet(UNetConfig(**KW)).eval()
    torch.manual_seed(0)
    pinned = MoFusionUNet(UNetConfig(**KW, pin_input=True)).eval()
    missing = pinned.load_state_dict(plain.state_dict(), strict=False).missing_keys
    assert sorted(missing) == ["pin_conv.bias", "pin_conv.weight"]
    return plain, pinned


def _pins(b=2, n=24, seed=1):
    g = torch.Generator().manual_seed(seed)
    mask = torch.zeros(b, 66, n, dtype=torch.bool)
    mask[:, :, ::6] = True
    return torch.randn(b, 66, n, generator=g), mask


def test_a_fresh_pin_layer_changes_nothing_so_a_trained_model_can_gain_it():
    plain, pinned = _pair()
    x, t = torch.randn(2, 66, 24), torch.tensor([700, 30])
    values, mask = _pins()
    with torch.no_grad():
        torch.testing.assert_close(pinned(x, t, pin_values=values, pin_mask=mask), plain(x, t))
        torch.testing.assert_close(pinned(x, t), plain(x, t))


def test_the_output_depends_on_the_pinned_values_only_where_pinned():
    _, pinned = _pair()
    with torch.no_grad():
        for p in pinned.pin_conv.parameters():
            p.normal_(std=0.3)
    x, t = torch.randn(2, 66, 24), torch.tensor([500, 500])
    values, mask = _pins()
    noise_elsewhere = torch.where(mask, values, torch.randn_like(values) * 10)
    with torch.no_grad():
        a = pinned(x, t, pin_values=values, pin_mask=mask)
        b = pinned(x, t, pin_values=noise_elsewhere, pin_mask=mask)    # free entries are ignored
        c = pinned(x, t, pin_values=values + 1.0, pin_mask=mask)       # pinned entries are read
        d = pinned(x, t)
        one = pinned(x, t, pin_values=values, pin_mask=mask[:1])       # a (1, C, N) mask broadcasts
    torch.testing.assert_close(a, b)
    torch.testing.assert_close(a, one)
    assert (a - c).abs().max() > 1e-3 and (a - d).abs().max() > 1e-3


def test_pin_arguments_are_checked():
    plain, pinned = _pair()
    x, t = torch.randn(1, 66, 16), torch.tensor([10])
    values, mask = _pins(1, 16)
    with pytest.raises(ModelInputError, match="not trained with pin inputs"):
        plain(x, t, pin_values=values, pin_mask=mask)
    with pytest.raises(ModelInputError, match="go together"):
        pinned(x, t, pin_values=values)
    with pytest.raises(ModelInputError, match="must match x"):
        pinned(x, t, pin_values=values[..., :8], pin_mask=mask[..., :8])


def test_pin_input_travels_in_the_config():
    cfg = UNetConfig(**KW, pin_input=True)
    assert UNetConfig.from_dict(cfg.to_dict()).pin_input is True
    assert UNetConfig.from_dict(UNetConfig(**KW).to_dict()).pin_input is False
