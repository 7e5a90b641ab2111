"""``music_locality``: a learnable per-head penalty on the time between a motion query and a music key."""
from __future__ import annotations

import numpy as np
import torch

from core.model import MoFusionUNet, UNetConfig
from core.model.attention import TransformerBlock

KW = dict(n_features=6, base_channels=8, channel_mults=(1, 2, 2, 2), time_embed_dim=16, context_dim=16,
          n_heads=4, ff_mult=1, dropout=0.0, music_dim=4, text_dim=5, max_text_tokens=8)


def _inputs(n=90, seed=1):
    g = torch.Generator().manual_seed(seed)
    la = round(n * 31.25 / 30)
    return (torch.randn(1, 6, n, generator=g), torch.tensor([300]), torch.randn(1, la, 4, generator=g),
            torch.randn(1, 3, 5, generator=g), torch.ones(1, 3, dtype=torch.bool))


def test_the_bias_is_minus_slope_times_distance_on_music_keys_only():
    block = TransformerBlock(16, 16, 4, 1, 0.0, music_locality=True)
    q = torch.tensor([0.0, 1.0, 2.0])
    keys = torch.tensor([float("nan"), 0.0, 0.5, 2.0, float("nan")])      # null, three music keys, text
    bias = block.music_bias(q, keys)
    slopes = torch.tensor(TransformerBlock.LOCALITY_SLOPES)
    torch.testing.assert_close(nn_softplus(block.locality), slopes)
    assert bias.shape == (4, 3, 5)
    assert (bias[..., 0] == 0).all() and (bias[..., 4] == 0).all()
    torch.testing.assert_close(bias[:, 1, 1:4], -slopes[:, None] * torch.tensor([1.0, 0.5, 1.0]))
    assert TransformerBlock(16, 16, 4, 1, 0.0).music_bias(q, keys) is None


def nn_softplus(x):
    return torch.nn.functional.softplus(x)


def test_local_heads_read_the_music_around_their_own_time_and_paths_agree():
    torch.manual_seed(0)
    model = MoFusionUNet(UNetConfig(**KW, music_locality=True)).eval()
    x, t, music, text, mask = _inputs()
    with torch.no_grad():
        fused = model(x, t, music, text, mask)
        captured, cap = model(x, t, music, text, mask, capture_attention=True)
    torch.testing.assert_close(fused, captured, atol=1e-5, rtol=1e-4)
    sharp = cap.music_attention("down0", head=3)                 # slope 8 per second
    peak_s = sharp.argmax(axis=1) / 31.25
    frame_s = np.arange(sharp.shape[0]) / 30.0
    assert np.median(np.abs(peak_s - frame_s)) < 0.15
    broad = cap.music_attention("down0", head=0)                 # slope 0.25 per second: nearly uniform
    assert broad.max(axis=1).mean() < 0.5 * sharp.max(axis=1).mean()


def test_a_model_without_locality_loads_into_one_with_it_and_only_the_slopes_are_new():
    torch.manual_seed(0)
    plain = MoFusionUNet(UNetConfig(**KW))
    local = MoFusionUNet(UNetConfig(**KW, music_locality=True))
    missing = local.load_state_dict(plain.state_dict(), strict=False).missing_keys
    assert missing and all(k.endswith(".locality") for k in missing)
    assert len(missing) == 7                                     # one per cross-modal block
    loss = local(*_inputs()[:3]).pow(2).mean()
    loss.backward()
    assert all(local.get_parameter(k).grad.abs().sum() > 0 for k in missing)
    assert UNetConfig.from_dict(local.cfg.to_dict()).music_locality is True


def test_the_cached_mask_gives_the_same_noise_at_every_step():
    torch.manual_seed(0)
    model = MoFusionUNet(UNetConfig(**KW, music_locality=True)).eval()
    x, t, music, text, mask = _inputs(60)
    cache = {}
    with torch.no_grad():
        plain = [model(x * s, t, music, text, mask) for s in (1.0, 0.5)]
        cached = [model(x * s, t, music, text, mask, cache=cache) for s in (1.0, 0.5)]
    assert any(isinstance(k, tuple) and k[0] == "mask" for k in cache["kv"])
    for a, b in zip(plain, cached, strict=True):
        torch.testing.assert_close(a, b, atol=1e-5, rtol=1e-4)
