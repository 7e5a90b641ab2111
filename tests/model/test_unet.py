"""MoFusionUNet: shapes at any length, the U-Net's structure, conditioning and attention capture."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from core.model import AttentionCapture, ModelInputError, MoFusionUNet, UNetConfig
from core.model.blocks import Downsample

TINY = dict(n_features=6, base_channels=8, channel_mults=(1, 2, 2, 2), time_embed_dim=16, context_dim=16,
            n_heads=2, ff_mult=1, dropout=0.0, music_dim=4, text_dim=5, max_text_tokens=8)


def tiny(**overrides) -> MoFusionUNet:
    torch.manual_seed(0)
    return MoFusionUNet(UNetConfig(**{**TINY, **overrides})).eval()


@pytest.fixture(scope="module")
def model():
    return tiny()


def inputs(b: int, n: int, lt: int = 3, seed: int = 1):
    g = torch.Generator().manual_seed(seed)
    la = max(1, round(n * 31.25 / 30))
    x = torch.randn(b, 6, n, generator=g)
    t = torch.randint(0, 1000, (b,), generator=g)
    music = torch.randn(b, la, 4, generator=g)
    text = torch.randn(b, lt, 5, generator=g)
    mask = torch.ones(b, lt, dtype=torch.bool)
    mask[:, -1] = False                     # one padded token
    return x, t, music, text, mask


@pytest.mark.parametrize("n", [1, 7, 37, 100, 301])
@pytest.mark.parametrize("b", [1, 2])
def test_output_shape_any_length(model, b, n):
    x, t, music, text, mask = inputs(b, n)
    with torch.no_grad():
        eps = model(x, t, music, text, mask)
    assert eps.shape == (b, 6, n)
    assert torch.isfinite(eps).all()


@pytest.mark.parametrize("n", [1, 8, 37, 100])
def test_exactly_three_downsamplings_to_ceil_n_over_8(model, n):
    downs = [m for m in model.modules() if isinstance(m, Downsample)]
    assert len(downs) == 3
    lengths = []
    hooks = [d.register_forward_hook(lambda mod, inp, out: lengths.append(out.shape[-1])) for d in downs]
    bottleneck = []
    hooks.append(model.mid_res1.register_forward_hook(lambda mod, inp, out: bottleneck.append(out.shape[-1])))
    try:
        x, t, music, text, mask = inputs(1, n)
        with torch.no_grad():
            model(x, t, music, text, mask)
    finally:
        for h in hooks:
            h.remove()
    n_pad = math.ceil(n / 8) * 8
    assert lengths == [n_pad // 2, n_pad // 4, n_pad // 8]
    assert bottleneck == [math.ceil(n / 8)]


def test_fused_and_capture_paths_agree(model):
    x, t, music, text, mask = inputs(2, 37)
    drop_m = torch.tensor([True, False])
    with torch.no_grad():
        fused = model(x, t, music, text, mask, drop_music=drop_m)
        captured, cap = model(x, t, music, text, mask, drop_music=drop_m, capture_attention=True)
    assert isinstance(fused, torch.Tensor)
    assert isinstance(cap, AttentionCapture)
    torch.testing.assert_close(fused, captured, atol=1e-5, rtol=1e-4)


def test_capture_shapes_rows_and_dropped_modalities(model):
    n, lt = 37, 4
    x, t, music, text, mask = inputs(2, n, lt=lt)
    with torch.no_grad():
        _, cap = model(x, t, music, text, mask, drop_music=torch.tensor([True, False]),
                       drop_text=torch.tensor([False, True]), capture_attention=True)
    la = music.shape[1]
    assert cap.layout == {"null": (0, 1), "music": (1, 1 + la), "text": (1 + la, 1 + la + lt)}
    assert cap.stride == {"down0": 1, "down1": 2, "down2": 4, "mid": 8, "up2": 4, "up1": 2, "up0": 1}
    ms, me = cap.layout["music"]
    ts, te = cap.layout["text"]
    for level, w in cap.maps.items():
        assert w.dtype == torch.float32 and w.device.type == "cpu" and not w.requires_grad
        assert w.shape == (2, 2, math.ceil(n / cap.stride[level]), 1 + la + lt)
        torch.testing.assert_close(w.sum(-1), torch.ones(w.shape[:-1]))
        assert w[0, :, :, ms:me].abs().max() < 1e-7          # sample 0: music dropped
        assert w[1, :, :, ts:te].abs().max() < 1e-7          # sample 1: text dropped
        assert w[0, :, :, te - 1].abs().max() < 1e-7         # padded text token
        assert w[1, :, :, ms:me].sum() > 0 and w[0, :, :, ts:te - 1].sum() > 0


def test_absent_condition_equals_dropped_condition(model):
    x, t, music, text, mask = inputs(2, 21)
    yes, no = torch.ones(2, dtype=torch.bool), torch.zeros(2, dtype=torch.bool)
    with torch.no_grad():
        both = model(x, t, music, text, mask)
        no_music = model(x, t, None, text, mask)
        drop_music = model(x, t, music, text, mask, drop_music=yes, drop_text=no)
        no_text = model(x, t, music, None)
        drop_text = model(x, t, music, text, mask, drop_text=yes)
        nothing = model(x, t)
        drop_all = model(x, t, music, text, mask, drop_music=yes, drop_text=yes)
    torch.testing.assert_close(no_music, drop_music, atol=1e-5, rtol=1e-4)
    torch.testing.assert_close(no_text, drop_text, atol=1e-5, rtol=1e-4)
    torch.testing.assert_close(nothing, drop_all, atol=1e-5, rtol=1e-4)
    assert not torch.allclose(both, no_music, atol=1e-4)
    assert not torch.allclose(both, no_text, atol=1e-4)


def test_per_sample_dropout_only_touches_flagged_samples(model):
    x, t, music, text, mask = inputs(2, 16)
    with torch.no_grad():
        kept = model(x, t, music, text, mask)
        mixed = model(x, t, music, text, mask, drop_music=torch.tensor([False, True]))
        none = model(x, t, None, text, mask)
    torch.testing.assert_close(mixed[0], kept[0], atol=1e-5, rtol=1e-4)
    torch.testing.assert_close(mixed[1], none[1], atol=1e-5, rtol=1e-4)


def test_shifting_music_in_time_changes_output(model):
    # A time shift that is a permutation of the music frames: attention without time encodings on the
    # music keys would be permutation invariant and give exactly the same output.
    x, t, music, _, _ = inputs(1, 40)
    with torch.no_grad():
        a = model(x, t, music)
        b = model(x, t, torch.roll(music, shifts=6, dims=1))
    assert not torch.allclose(a, b, atol=1e-4)


def test_unconditional_model_self_attends():
    m = tiny(music_dim=0, text_dim=0)
    assert m.conditioning is None
    n = 37
    x = torch.randn(2, 6, n)
    t = torch.tensor([0, 999])
    with torch.no_grad():
        fused = m(x, t)
        eps, cap = m(x, t, capture_attention=True)
    assert eps.shape == (2, 6, n)
    torch.testing.assert_close(fused, eps, atol=1e-5, rtol=1e-4)
    assert cap.layout == {}
    for level, w in cap.maps.items():
        nq = math.ceil(n / cap.stride[level])
        assert w.shape == (2, 2, nq, nq)            # keys: motion tokens, padded frames cropped
        torch.testing.assert_close(w.sum(-1), torch.ones(w.shape[:-1]))   # padded keys got no weight
    with pytest.raises(ModelInputError, match="unconditional"):
        m(x, t, music=torch.randn(2, 5, 4))
    with pytest.raises(ValueError, match="music"):
        cap.music_attention()


def test_gradients_reach_every_parameter():
    m = tiny(dropout=0.1).train()
    x, t, music, text, mask = inputs(2, 19)
    m(x, t, music, text, mask).pow(2).mean().backward()
    missing = [name for name, p in m.named_parameters() if p.grad is None]
    assert not missing, f"parameters outside the graph (would break DDP): {missing}"
    dead = [name for name, p in m.named_parameters() if p.grad.abs().sum() == 0]
    assert not dead, f"parameters with all-zero gradients: {dead}"


def test_music_attention_helper(model):
    n = 30
    x, t, music, text, mask = inputs(1, n)
    with torch.no_grad():
        _, cap = model(x, t, music, text, mask, capture_attention=True)
    la = music.shape[1]
    assert cap.n_frames == n
    avg = cap.music_attention()
    mid = cap.music_attention("mid", head=1)
    assert isinstance(avg, np.ndarray) and avg.shape == (n, la) and mid.shape == (n, la)
    assert (avg >= 0).all() and (avg.sum(1) <= 1 + 1e-5).all()
    # the bottleneck row i covers frames 8i .. 8i+7
    np.testing.assert_allclose(mid[8:16], np.repeat(cap.maps["mid"][0, 1, 1:2, 1:1 + la].numpy(), 8, 0))
    levels = np.mean([cap.music_attention(lv) for lv in cap.maps], axis=0)
    np.testing.assert_allclose(avg, levels, atol=1e-6)
    with pytest.raises(ValueError, match="bottom"):
        cap.music_attention("bottom")
    with pytest.raises(ValueError, match="head 5"):
        cap.music_attention(head=5)
    with torch.no_grad():
        _, text_only = model(x, t, None, text, mask, capture_attention=True)
    with pytest.raises(ValueError, match="no 'music' condition"):
        text_only.music_attention()


def test_timesteps_int_float_and_scalar_agree(model):
    x, _, music, _, _ = inputs(2, 9)
    with torch.no_grad():
        a = model(x, torch.tensor([250, 250]), music)
        b = model(x, torch.tensor([250.0, 250.0]), music)
        c = model(x, 250, music)
        d = model(x, torch.tensor([10, 250]), music)
    torch.testing.assert_close(a, b)
    torch.testing.assert_close(a, c)
    assert not torch.allclose(a[0], d[0], atol=1e-4)


def test_no_hard_coded_dtypes(model):
    x, t, music, text, mask = inputs(1, 12)
    m64 = tiny().double()
    with torch.no_grad():
        out64 = m64(x.double(), t, music.double(), text.double(), mask)
        with torch.autocast("cpu", dtype=torch.bfloat16):
            out_bf16, cap = model(x, t, music, text, mask, capture_attention=True)
    assert out64.dtype == torch.float64 and out64.shape == (1, 6, 12)
    assert torch.isfinite(out_bf16).all() and cap.maps["mid"].dtype == torch.float32


def test_bad_inputs_name_the_problem(model):
    x, t, music, text, mask = inputs(2, 10)
    with pytest.raises(ModelInputError, match="n_features=6"):
        model(torch.randn(2, 5, 10), t)
    with pytest.raises(ModelInputError, match="t must"):
        model(x, torch.tensor([1, 2, 3]))
    with pytest.raises(ModelInputError, match="music_dim=4"):
        model(x, t, music=torch.randn(2, 10, 3))
    with pytest.raises(ModelInputError, match="max_text_tokens=8"):
        model(x, t, text=torch.randn(2, 9, 5))
    with pytest.raises(ModelInputError, match="text_mask"):
        model(x, t, text=text, text_mask=torch.ones(2, 2, dtype=torch.bool))
    with pytest.raises(ModelInputError, match="drop_music"):
        model(x, t, music, drop_music=torch.tensor([1, 0]))
    with pytest.raises(ModelInputError, match="no text conditioning"):
        tiny(text_dim=0)(x, t, text=text)


def test_context_cache_gives_the_same_noise_and_is_reused():
    """The sampler's per-run cache (context tokens and block keys/values) changes nothing but the work done."""
    from core.model import MoFusionUNet, UNetConfig
    torch.manual_seed(0)
    m = MoFusionUNet(UNetConfig(n_features=66, base_channels=8, channel_mults=(1, 1, 2, 2), time_embed_dim=16,
                                context_dim=16, n_heads=2, dropout=0.0)).eval()
    x, music = torch.randn(2, 66, 40), torch.randn(2, 42, 80)
    text, mask = torch.randn(2, 5, 384), torch.ones(2, 5, dtype=torch.bool)
    drop = torch.tensor([False, True])
    cache: dict = {}
    with torch.no_grad():
        for t in (900, 500, 10):
            tt = torch.full((2,), t)
            ref = m(x, tt, music=music, text=text, text_mask=mask, drop_music=drop)
            got = m(x, tt, music=music, text=text, text_mask=mask, drop_music=drop, cache=cache)
            torch.testing.assert_close(got, ref)
    projections = [k for k in cache["kv"] if isinstance(k, int)]
    assert "context" in cache and len(projections) == 7        # one entry per cross-attention block


def test_the_run_cache_holds_the_pin_and_rhythm_inputs_only_for_the_tensors_they_came_from():
    """Pins, rhythm and the queries' time encoding are computed at a run's first step and reused; a call with
    other pins (a new run sharing a cache by mistake, or the editor's second pass) gets its own, not the old."""
    from core.model import MoFusionUNet, UNetConfig
    torch.manual_seed(0)
    m = MoFusionUNet(UNetConfig(n_features=66, base_channels=8, channel_mults=(1, 1, 2, 2), time_embed_dim=16,
                                context_dim=16, n_heads=2, dropout=0.0, pin_input=True, pin_interp=True,
                                pin_base="hermite", prediction="x0", rhythm_dim=4)).eval()
    from core.diffusion import NoiseSchedule
    m.set_noise_schedule(NoiseSchedule().alphas_cumprod)
    for p in (m.pin_conv, m.rhythm_conv, m.out[-1]):        # zero-initialised: give them weights that show
        torch.nn.init.normal_(p.weight, std=0.3)
        torch.nn.init.normal_(p.bias, std=0.3)
    x, music, rhythm = torch.randn(2, 66, 40), torch.randn(2, 42, 80), torch.randn(2, 40, 4)
    mask = torch.zeros(2, 66, 40, dtype=torch.bool)
    mask[:, :, ::10] = True
    pins_a, pins_b = torch.randn(2, 66, 40) * mask, torch.randn(2, 66, 40) * mask
    cache: dict = {}
    with torch.no_grad():
        for t in (900, 10):
            tt = torch.full((2,), t)
            ref = m(x, tt, music=music, rhythm=rhythm, pin_values=pins_a, pin_mask=mask)
            got = m(x, tt, music=music, rhythm=rhythm, pin_values=pins_a, pin_mask=mask, cache=cache)
            torch.testing.assert_close(got, ref)
        assert "inputs" in cache and any(isinstance(k, tuple) and k[0] == "qtime" for k in cache["kv"])
        other = m(x, tt, music=music, rhythm=rhythm, pin_values=pins_b, pin_mask=mask, cache=cache)
        torch.testing.assert_close(other, m(x, tt, music=music, rhythm=rhythm, pin_values=pins_b, pin_mask=mask))
        assert not torch.allclose(other, ref)
        # nothing pinned: the pin layer adds its bias, exactly what a convolution of zero pins gives
        free = m(x, tt, music=music)
        m.pin_conv.weight.data.mul_(0)    # the zero-pin path must not read the weights ...
        torch.testing.assert_close(m(x, tt, music=music), free, rtol=0, atol=0)
        m.pin_conv.bias.data.add_(1.0)    # ... but it must read the bias
        assert not torch.allclose(m(x, tt, music=music), free)


def test_eps_skip_adds_the_linear_baseline_and_travels_in_the_state_dict():
    """eps_skip: eps = F(x_t) + sqrt(1 - abar_t) x_t; the coefficients are a buffer saved with the weights."""
    from core.diffusion import NoiseSchedule
    from core.model import MoFusionUNet, UNetConfig
    cfg = UNetConfig(n_features=66, base_channels=8, channel_mults=(1, 1, 2, 2), time_embed_dim=16, context_dim=16,
                     n_heads=2, dropout=0.0, music_dim=0, text_dim=0, eps_skip=True)
    m = MoFusionUNet(cfg).eval()
    abar = NoiseSchedule().alphas_cumprod
    m.set_noise_schedule(abar)
    torch.nn.init.zeros_(m.out[-1].weight)
    torch.nn.init.zeros_(m.out[-1].bias)
    x, t = torch.randn(2, 66, 24), torch.tensor([999, 10])
    with torch.no_grad():
        eps = m(x, t)
    expected = (1 - abar[t]).sqrt().float()[:, None, None] * x
    torch.testing.assert_close(eps, expected)
    fresh = MoFusionUNet(cfg)
    fresh.load_state_dict(m.state_dict())
    torch.testing.assert_close(fresh.eps_skip_coef, m.eps_skip_coef)


def test_removed_noise_options_load_when_off_and_are_refused_by_name_when_on():
    """noise_path / noise_wide_taps are gone: configs that carry them switched off (the bundled model's,
    earlier checkpoints) still load; one that switches either on is refused, naming the removed option."""
    from core.model import UNetConfig
    from core.model.config import ModelConfigError
    base = dict(n_features=66, base_channels=8, channel_mults=[1, 1, 2, 2], n_heads=2, eps_skip=True)
    old = UNetConfig.from_dict({**base, "noise_path": False, "noise_wide_taps": 0})
    assert old == UNetConfig.from_dict(base) and "noise_path" not in old.to_dict()
    for key, value in (("noise_path", True), ("noise_wide_taps", 31), ("noise_path", 0)):
        with pytest.raises(ModelConfigError, match=f"the option {key} was removed"):
            UNetConfig.from_dict({**base, key: value})


def test_the_bundled_model_loads_and_so_does_its_config_as_an_earlier_version_wrote_it(tmp_path):
    import json

    from core.pipeline import Pipeline, demo_checkpoint
    if not demo_checkpoint().exists():
        pytest.skip(f"no bundled model at {demo_checkpoint()}")
    pipe = Pipeline.from_checkpoint(device="cpu", threads=1)
    assert pipe.ucfg.n_features == 3 * pipe.skeleton.n_joints
    # the options an earlier version wrote with their off values (noise_path, noise_wide_taps) still load
    old = tmp_path / "old"
    old.mkdir()
    config = json.loads((demo_checkpoint() / "config.json").read_text())
    config["model"] |= {"noise_path": False, "noise_wide_taps": 0}
    (old / "config.json").write_text(json.dumps(config))
    (old / "model.safetensors").symlink_to(demo_checkpoint() / "model.safetensors")
    again = Pipeline.from_checkpoint(old, device="cpu", threads=1)
    assert again.ucfg == pipe.ucfg


def test_the_eps_skip_runs_in_float32_under_bf16_autocast():
    """With the U-Net's own output silenced, what is left (eps_skip) is the same under bf16 autocast as in
    float32: bf16 would round a root 4 units from zero by 0.016, more than the noise left at the last steps."""
    from core.diffusion import NoiseSchedule
    m = tiny(eps_skip=True)
    m.set_noise_schedule(NoiseSchedule().alphas_cumprod)
    with torch.no_grad():
        for p in m.out.parameters():
            p.zero_()
    x, t, music, text, mask = inputs(1, 24)
    x = x + 4.0
    with torch.no_grad():
        full = m(x, t, music, text, mask)
        with torch.autocast("cpu", dtype=torch.bfloat16):
            mixed = m(x, t, music, text, mask)
    assert mixed.dtype == torch.float32
    torch.testing.assert_close(mixed, full, atol=1e-5, rtol=1e-5)
