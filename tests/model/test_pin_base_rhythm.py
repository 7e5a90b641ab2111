"""The interpolation base of in-betweening (model.pin_base) and the rhythm channels (model.rhythm_dim)."""
from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.interpolate import CubicHermiteSpline

from core.diffusion import NoiseSchedule
from core.model import MoFusionUNet, UNetConfig
from core.model.config import ModelConfigError
from core.model.unet import hermite_pins, interpolate_pins

TINY = dict(n_features=66, base_channels=8, channel_mults=(1, 1, 2, 2), kernel_size=3, time_embed_dim=16,
            context_dim=16, n_heads=2, ff_mult=1, dropout=0.0)


def _net(**kw) -> MoFusionUNet:
    torch.manual_seed(0)
    net = MoFusionUNet(UNetConfig(**{**TINY, **kw})).eval()
    net.set_noise_schedule(NoiseSchedule().alphas_cumprod)
    return net


def test_hermite_pins_is_catmull_rom_through_the_keys():
    torch.manual_seed(1)
    n = 61
    values = torch.randn(1, 3, n).cumsum(-1)
    keys = np.array([0, 12, 30, 41, 60])
    mask = torch.zeros(1, 3, n, dtype=torch.bool)
    mask[..., keys] = True
    mask[0, 2] = False                                   # a channel without pins stays 0
    mask[0, 1, 50:] = False                              # held flat after its last pin
    got = hermite_pins(torch.where(mask, values, 0.0), mask)
    k = keys.astype(float)
    v = values[0, 0, keys].numpy()
    tangents = np.empty_like(v)
    tangents[1:-1] = (v[2:] - v[:-2]) / (k[2:] - k[:-2])
    tangents[0], tangents[-1] = (v[1] - v[0]) / (k[1] - k[0]), (v[-1] - v[-2]) / (k[-1] - k[-2])
    np.testing.assert_allclose(got[0, 0].numpy(), CubicHermiteSpline(k, v, tangents)(np.arange(n)), atol=1e-5)
    assert torch.all(got[0, 2] == 0)
    assert torch.allclose(got[0, 1, 41:], values[0, 1, 41].expand(n - 41))
    # through every key exactly, like the linear interpolation
    assert torch.allclose(got[mask], values[mask]) and torch.allclose(interpolate_pins(values * mask, mask)[mask],
                                                                      values[mask])


@pytest.mark.parametrize("base", ["linear", "hermite"])
def test_an_untrained_model_in_betweens_exactly_like_its_interpolation(base):
    net = _net(prediction="x0", pin_input=True, pin_interp=True, pin_base=base)
    sched = NoiseSchedule()
    torch.manual_seed(2)
    x = torch.randn(2, 66, 48)
    t = torch.tensor([5, 700])
    values = torch.randn(2, 66, 48)
    mask = torch.zeros(2, 66, 48, dtype=torch.bool)
    mask[:, :, ::15] = True
    with torch.no_grad():
        x0 = sched.predict_x0(x, t, net(x, t, pin_values=torch.where(mask, values, 0.0), pin_mask=mask))
        expect = {"linear": interpolate_pins, "hermite": hermite_pins}[base](torch.where(mask, values, 0.0), mask)
        assert torch.allclose(x0, expect, atol=1e-4)
        # no pins: the base is zero, and so is the untrained estimate
        assert sched.predict_x0(x, t, net(x, t)).abs().max() < 1e-4


def test_rhythm_channels_start_silent_and_are_dropped_with_the_music():
    net = _net(rhythm_dim=5)
    x, t = torch.randn(2, 66, 40), torch.tensor([10, 400])
    music = torch.randn(2, 42, 80)
    rhythm = torch.randn(2, 40, 5)
    with torch.no_grad():
        plain = net(x, t, music=music)
        assert torch.equal(net(x, t, music=music, rhythm=rhythm), plain)        # zero-initialised
        torch.nn.init.normal_(net.rhythm_conv.weight)
        keep = net(x, t, music=music, rhythm=rhythm, drop_music=torch.tensor([False, True]))
        drop_all = net(x, t, music=music, drop_music=torch.tensor([False, True]))
    assert not torch.allclose(keep[0], drop_all[0])          # heard where the music is kept
    assert torch.allclose(keep[1], drop_all[1])              # silent where it is dropped (guidance's null)


def test_options_are_checked_by_name():
    with pytest.raises(ModelConfigError, match="pin_base must be one of"):
        UNetConfig(**TINY, pin_base="cubic")
    with pytest.raises(ModelConfigError, match="pin_base needs pin_input"):
        UNetConfig(**TINY, pin_base="linear", prediction="x0")
    with pytest.raises(ModelConfigError, match="rhythm_dim needs music"):
        UNetConfig(**{**TINY, "music_dim": 0}, rhythm_dim=4)
    net = _net(rhythm_dim=4)
    from core.model.config import ModelInputError
    with pytest.raises(ModelInputError, match="rhythm must have shape"):
        net(torch.randn(1, 66, 16), torch.tensor([3]), music=torch.randn(1, 17, 80), rhythm=torch.randn(1, 15, 4))
    with pytest.raises(ModelInputError, match="reads no rhythm"):
        _net()(torch.randn(1, 66, 16), torch.tensor([3]), rhythm=torch.randn(1, 16, 4))


def test_a_preconditioned_model_passes_a_nearly_clean_input_through():
    """model.precondition: M0_hat = b + sqrt(abar) (x_t - sqrt(abar) b) + sqrt(1 - abar) F. With F = 0 (an
    untrained pin-base model's zeroed output) the estimate is x_t itself where x_t is nearly clean, and the
    pins' interpolation where it is nearly pure noise; without the option it is the interpolation everywhere."""
    sched = NoiseSchedule()
    torch.manual_seed(3)
    x0 = torch.randn(1, 66, 48)
    mask = torch.zeros(1, 66, 48, dtype=torch.bool)
    mask[:, :, ::15] = True
    pins = {"pin_values": torch.where(mask, x0, 0.0), "pin_mask": mask}
    base = hermite_pins(pins["pin_values"], mask)
    noise = torch.randn(1, 66, 48)
    pre = _net(prediction="x0", pin_input=True, pin_interp=True, pin_base="hermite", precondition=True)
    plain = _net(prediction="x0", pin_input=True, pin_interp=True, pin_base="hermite")
    for t, near in ((2, "input"), (999, "base")):
        tb = torch.tensor([t])
        xt = sched.q_sample(x0, tb, noise)
        with torch.no_grad():
            m_pre = sched.predict_x0(xt, tb, pre(xt, tb, **pins))
            m_plain = sched.predict_x0(xt, tb, plain(xt, tb, **pins))
        c0 = float(sched.alphas_cumprod[t]) ** 0.5
        torch.testing.assert_close(m_pre, base + c0 * (xt - c0 * base), atol=2e-4, rtol=1e-4)
        torch.testing.assert_close(m_plain, base, atol=2e-4, rtol=1e-4)
        err_pre = float((m_pre - x0).abs().mean())
        if near == "input":
            assert err_pre < 0.05 < float((m_plain - x0).abs().mean())
        else:
            assert float((m_pre - base).abs().mean()) < 0.05


def test_precondition_needs_an_x0_model():
    with pytest.raises(ModelConfigError, match="precondition"):
        UNetConfig(**TINY, precondition=True)
