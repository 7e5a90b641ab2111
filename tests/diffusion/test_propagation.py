"""The ``propagate`` pin enforcement: the correction at the pins, spread to the free frames."""
import numpy as np
import pytest
import torch
from diffusion_fakes import GaussianDenoiser

from core.diffusion import Constraint, SampleRequest, sample
from core.diffusion.propagation import Propagator, fade
from core.request_settings import RequestSettings


def test_fade_is_a_raised_cosine_with_flat_ends():
    d = np.arange(0, 12)
    w = fade(d, 10)
    assert w[0] == 1.0 and np.all(w[10:] == 0.0) and np.all(np.diff(w) <= 0)
    np.testing.assert_allclose(w[5], 0.5)
    h = 1e-4                                           # zero slope at both ends: no velocity jump
    assert abs(fade(np.array([h]), 10)[0] - 1.0) / h < 1e-3
    assert abs(fade(np.array([10 - h]), 10)[0]) / h < 1e-3
    assert np.all(fade(d, 0) == 0.0)


def test_linear_between_pins_and_fading_beyond_them():
    n = 14
    mask = np.zeros((n, 1), bool)
    mask[[3, 7], 0] = True
    r = np.zeros((n, 1))
    r[3], r[7] = 1.0, 3.0
    r[[0, 5, 10]] = 99.0                               # unpinned entries are never read
    out = Propagator.from_mask(mask, fade_frames=4).spread(r)[:, 0]
    np.testing.assert_allclose(out[3:8], [1.0, 1.5, 2.0, 2.5, 3.0])
    np.testing.assert_allclose(out[:3], 1.0 * fade(np.array([3, 2, 1]), 4))
    np.testing.assert_allclose(out[8:], 3.0 * fade(np.arange(1, 7), 4))
    assert np.all(out[11:] == 0.0)


def test_channels_with_different_pins_are_spread_separately_and_free_channels_untouched():
    n = 10
    mask = np.zeros((n, 3), bool)
    mask[[0, 9], 0] = True                              # channel 0: both ends
    mask[4, 1] = True                                   # channel 1: one frame
    r = np.zeros((2, n, 3))
    r[:, 0, 0], r[:, 9, 0] = [0.0, 2.0], [9.0, 2.0]
    r[:, 4, 1] = [1.0, -1.0]
    out = Propagator.from_mask(mask, fade_frames=3).spread(r)
    np.testing.assert_allclose(out[0, :, 0], np.arange(n, dtype=float))
    np.testing.assert_allclose(out[1, :, 0], 2.0)
    np.testing.assert_allclose(out[1, :, 1], -out[0, :, 1])
    np.testing.assert_allclose(out[0, 4:8, 1], fade(np.arange(4), 3))
    assert np.all(out[..., 2] == 0.0)


def test_torch_and_numpy_spreads_agree():
    rng = np.random.default_rng(0)
    mask = rng.random((30, 6)) < 0.2
    mask[:, 5] = False
    prop = Propagator.from_mask(mask, fade_frames=5)
    r = rng.normal(size=(3, 30, 6))
    want = prop.spread(r)
    got = prop.spread_torch(torch.as_tensor(r.transpose(0, 2, 1).copy())).numpy().transpose(0, 2, 1)
    np.testing.assert_allclose(got, want, atol=1e-12)


@pytest.fixture
def stubborn(schedule):
    """A model whose clean motion is a constant 0 (tiny variance): it never follows a pin by itself."""
    return GaussianDenoiser(schedule, mu=[0.0] * 6, var=[1e-4] * 6)


def _run(model, schedule, unit_normalizer, constraint, enforcement, n=40):
    req = SampleRequest(n_frames=n, constraint=constraint, fade_frames=8, settings=RequestSettings(steps=10, sampler="ddim", enforcement=enforcement, seed=1))
    return sample(model, schedule, unit_normalizer, req).positions[0]


def test_a_forecast_leaves_its_seed_without_a_jump(stubborn, schedule, unit_normalizer):
    seed = np.zeros((40, 2, 3))
    seed[:, :, 1] = 3.0           # the seed floats 3 m up, where the model would not go (height is not recentred)
    c = Constraint.seed_frames(seed, 10)
    for enforcement, jump_ok in (("propagate", True), ("replace_x0", False), ("replace_xt", False)):
        p = _run(stubborn, schedule, unit_normalizer, c, enforcement)
        jump = np.abs(p[10] - p[9]).max()
        np.testing.assert_allclose(p[:10], seed[:10], atol=1e-5)
        assert (jump < 0.2) == jump_ok, (enforcement, jump)
    p = _run(stubborn, schedule, unit_normalizer, c, "propagate")
    assert np.abs(np.diff(p[:, :, 1], axis=0)).max() < 3.0 / 8 * 1.7     # spread over the fade, not a step
    assert np.abs(p[25:, :, 1]).max() < 0.1                              # the model's own motion afterwards


def test_inbetweens_follow_the_keyframes_instead_of_spiking(stubborn, schedule, unit_normalizer):
    keys = np.zeros((40, 2, 3))
    keys[:, :, 2] = np.linspace(0.0, 4.0, 40)[:, None]                 # a walk along z
    c = Constraint.keyframes(keys, [0, 13, 26, 39])
    p = _run(stubborn, schedule, unit_normalizer, c, "propagate")
    np.testing.assert_allclose(p[:, :, 2], keys[:, :, 2], atol=0.05)
    spiky = _run(stubborn, schedule, unit_normalizer, c, "replace_x0")
    assert np.abs(spiky[:, :, 2] - keys[:, :, 2]).mean() > 1.0
