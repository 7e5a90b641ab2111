"""Steps on the coarse levels of the last full pass (``reuse_deep``, ``RequestSettings.full_pass_every``): the
finest level's pass reads exactly what a full pass would have given it, and the sampler runs the whole network
only on the steps it says."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from core.diffusion import NoiseSchedule, SampleRequest, sample
from core.model import MoFusionUNet, UNetConfig
from core.motion_repr import Normalizer
from core.request_settings import RequestSettings

KW = dict(n_features=6, base_channels=8, channel_mults=(1, 2, 2, 2), time_embed_dim=16, context_dim=16,
          n_heads=4, ff_mult=1, dropout=0.0, music_dim=80, text_dim=384, max_text_tokens=8)


def _model():
    torch.manual_seed(0)
    model = MoFusionUNet(UNetConfig(**KW)).eval()
    for p in model.parameters():        # out of the zero init of the output and pin layers: every level counts
        p.data.normal_(0.0, 0.3)
    return model


def _count_deep(model) -> list[int]:
    calls = [0]
    model.mid_attn.register_forward_hook(lambda *_: calls.__setitem__(0, calls[0] + 1))
    return calls


def _inputs(n=45, b=2):
    g = torch.Generator().manual_seed(1)
    la = round(n * 31.25 / 30)
    return (torch.randn(b, 6, n, generator=g), torch.tensor([500] * b), torch.randn(b, la, 80, generator=g),
            torch.randn(b, 3, 384, generator=g), torch.ones(b, 3, dtype=torch.bool))


def test_a_pass_on_the_coarse_levels_of_the_same_input_equals_the_full_pass():
    model = _model()
    deep = _count_deep(model)
    x, t, music, text, mask = _inputs()
    cache = {}
    with torch.no_grad():
        full = model(x, t, music, text, mask, cache=cache)
        reused = model(x, t, music, text, mask, cache=cache, reuse_deep=True)
        # another step: the finest level sees the new x_t and t, the coarse levels stay as they were
        other = model(x.flip(-1), t // 2, music, text, mask, cache=cache, reuse_deep=True)
    assert deep[0] == 1
    torch.testing.assert_close(reused, full, atol=1e-5, rtol=1e-5)
    assert (other - full).abs().max() > 1e-2


def test_without_a_full_pass_to_reuse_the_pass_is_full():
    model = _model()
    deep = _count_deep(model)
    x, t, music, text, mask = _inputs()
    with torch.no_grad():
        plain = model(x, t, music, text, mask)
        first = model(x, t, music, text, mask, cache={}, reuse_deep=True)       # nothing kept yet
        assert deep[0] == 2
        cache = {}
        model(x, t, music, text, mask, cache=cache)
        kept = {"deep": cache["deep"]}          # coarse features of a batch of two, asked for a batch of one
        one = model(x[:1], t[:1], music[:1], text[:1], mask[:1], cache=kept, reuse_deep=True)
        assert deep[0] == 4
        model(x, t, music, text, mask, reuse_deep=True)                              # no cache at all
        assert deep[0] == 5
        _, capture = model(x, t, music, text, mask, cache=cache, reuse_deep=True, capture_attention=True)
        assert deep[0] == 6 and "mid" in capture.maps                               # a capture sees every level
    torch.testing.assert_close(first, plain, atol=1e-5, rtol=1e-5)
    assert one.shape == (1, 6, 45)


@pytest.mark.parametrize("every,steps,full", [(1, 7, 7), (3, 7, 3), (3, 8, 4), (2, 8, 5), (20, 5, 2), (3, 1, 1)])
def test_the_sampler_runs_the_whole_network_every_so_many_steps(every, steps, full):
    model = _model()
    deep = _count_deep(model)
    n = 30
    settings = RequestSettings(steps=steps, full_pass_every=every, guidance_text=2.5)
    text = (np.zeros((3, 384), np.float32), np.array([True, True, False]))
    request = SampleRequest(n_frames=n, settings=settings, music=np.zeros((round(n * 31.25 / 30), 80), np.float32),
                            text=text, capture_attention=True)
    reports = []
    result = sample(model, NoiseSchedule(), Normalizer(np.zeros(6), np.ones(6)), request, progress=reports.append)
    assert deep[0] == full       # steps 0, k, 2k, ... and the last; one batched pass each (text guided: two rows)
    assert np.isfinite(result.positions).all() and len(reports) == steps
    # the attention comes from the whole passes only
    assert [r.attention is not None for r in reports] == [every == 1 or i % every == 0 or i == steps - 1
                                                          for i in range(steps)]
