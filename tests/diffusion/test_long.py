import numpy as np
import pytest
from diffusion_fakes import ConditionProbe, GPDenoiser

import core.diffusion.long as long_mod
from core.diffusion import Constraint, SampleRequest, generate_long, sample, window_starts
from core.motion_repr import positions_to_features
from core.names import ENFORCEMENTS
from core.request_settings import RequestSettings

J = 2


def _drain(gen):
    reports = []
    try:
        while True:
            reports.append(next(gen))
    except StopIteration as stop:
        return stop.value, reports


def _disp(p):
    """(B, N, J, 3) -> (B, N-1) largest joint displacement between consecutive frames."""
    return np.linalg.norm(np.diff(p, axis=1), axis=-1).max(-1)


def test_window_layout():
    assert window_starts(50, 60, 10) == [0]
    assert window_starts(70, 24, 8) == [0, 16, 32, 46]
    assert window_starts(64, 24, 8) == [0, 16, 32, 40]


def test_long_motion_is_seamless_and_pinned_overlaps_exact(schedule, unit_normalizer, monkeypatch):
    seen = []
    real = long_mod.sample_stream

    def spy(model, sched, norm, req, device="cpu", precision="fp32"):
        seen.append(req)
        return real(model, sched, norm, req, device, precision)

    monkeypatch.setattr(long_mod, "sample_stream", spy)
    model = GPDenoiser(schedule, lengthscale=4.0)
    req = SampleRequest(n_frames=70, settings=RequestSettings(steps=20, sampler="dpmpp", candidates=3, seed=1))
    result, reports = _drain(generate_long(model, schedule, unit_normalizer, req, window=24, overlap=8))
    assert result.positions.shape == (3, 70, J, 3) and result.n_steps == 4 * 20
    assert [r.n_frames for r in seen] == [24] * 4          # one window's worth of tensors per run
    ends = [r for r in reports if r.window_positions is not None]
    assert [r.window for r in ends] == [0, 1, 2, 3] and len(reports) == 80
    starts = [0, 16, 32, 46]
    for w in range(1, 4):
        s, prev_end = starts[w], starts[w - 1] + 24
        prev = ends[w - 1].window_positions[:, s - starts[w - 1]:]
        np.testing.assert_allclose(ends[w].window_positions[:, :prev_end - s], prev, atol=1e-5, rtol=0)
        # recentred: the window is handed its pins with the root's XZ at its first frame moved to the origin
        c = seen[w].constraint
        assert c.mask[:prev_end - s].all() and not c.mask[prev_end - s:].any()
        np.testing.assert_allclose(c.values[:, 0, 0, [0, 2]], 0.0, atol=1e-6)
        offset = result.positions[:, s, 0, [0, 2]]
        k = prev_end - s
        np.testing.assert_allclose(c.values[:, :k, :, :][..., [0, 2]] + offset[:, None, None],
                                   result.positions[:, s:prev_end][..., [0, 2]], atol=1e-5)
    # Hard replacement with 20 ODE steps leaves at most a mild kink where the pins end (frames 24, 40, 48)
    d = _disp(result.positions)
    seams = [23, 39, 47]
    others = np.setdiff1d(np.arange(69), seams)
    assert d[:, seams].max() <= 1.5 * d[:, others].max()


class _WalkDenoiser(GPDenoiser):
    """Data = one smooth reference motion: a fixed pose walking along +X at ``v`` per frame from the origin.
    Exact eps for a point mass: (x_t - sqrt(abar) mu) / sqrt(1 - abar)."""

    def __init__(self, schedule, pose, v):
        super().__init__(schedule)
        self.pose, self.v = pose, v

    def forward(self, x, t, music=None, text=None, text_mask=None, drop_music=None, drop_text=None):
        import torch
        n = x.shape[-1]
        walk = np.broadcast_to(self.pose, (n, J, 3)).copy()
        walk[:, :, 0] += self.v * np.arange(n)[:, None]
        mu = torch.as_tensor(positions_to_features(walk).T[None], dtype=torch.float64)
        a2 = self.abar[t.long()].reshape(-1, 1, 1)
        return ((x.double() - a2.sqrt() * mu) / (1 - a2).sqrt()).float()


@pytest.mark.parametrize("enforcement", ENFORCEMENTS)
def test_seams_are_invisible_on_a_smooth_reference(schedule, unit_normalizer, enforcement):
    """Recentred windows continue the reference exactly: the stitched walk has the same step everywhere
    (without recentring every seam would jump back by the distance walked)."""
    pose = np.array([[0.0, 0.9, 0.0], [0.1, 1.4, 0.05]])
    model = _WalkDenoiser(schedule, pose, v=0.05)
    req = SampleRequest(n_frames=70, settings=RequestSettings(steps=10, sampler="ddim", enforcement=enforcement, candidates=2))
    result, _ = _drain(generate_long(model, schedule, unit_normalizer, req, window=24, overlap=8))
    d = _disp(result.positions)
    assert d.max() <= d[:, np.setdiff1d(np.arange(69), [23, 39, 47, 15, 31, 45])].max() + 1e-4
    np.testing.assert_allclose(result.positions[:, :, 0, 0], np.broadcast_to(0.05 * np.arange(70), (2, 70)),
                               atol=1e-3)


def test_single_window_equals_plain_sampling(schedule, unit_normalizer):
    model = GPDenoiser(schedule)
    req = SampleRequest(n_frames=20, settings=RequestSettings(steps=5, seed=3, candidates=2))
    result, _ = _drain(generate_long(model, schedule, unit_normalizer, req, window=24, overlap=8))
    np.testing.assert_array_equal(result.positions, sample(model, schedule, unit_normalizer, req).positions)


def test_music_is_sliced_per_window_and_user_pins_span_windows(schedule, unit_normalizer):
    probe = ConditionProbe()
    music = np.repeat(np.arange(200, dtype=np.float32)[:, None], 80, axis=1)   # row i holds the value i
    target = np.random.default_rng(0).normal(size=(70, J, 3)) + np.array([5.0, 0.0, -3.0])
    user = Constraint.keyframes(target, [5, 30, 60])
    req = SampleRequest(n_frames=70, music=music, constraint=user, settings=RequestSettings(steps=3, guidance_music=1.0))
    result, _ = _drain(generate_long(probe, schedule, unit_normalizer, req, window=24, overlap=8))
    firsts = [c["music"][0, 0, 0].item() for c in probe.calls[::3]]
    assert firsts == [round(s * 31.25 / 30) for s in (0, 16, 32, 46)]
    assert probe.calls[0]["music"].shape[1] == round(24 * 31.25 / 30)
    np.testing.assert_allclose(result.positions[0, [5, 30, 60]], target[[5, 30, 60]], atol=1e-5, rtol=0)


def test_long_errors(schedule, unit_normalizer):
    model = GPDenoiser(schedule)
    with pytest.raises(ValueError, match="overlap"):
        generate_long(model, schedule, unit_normalizer, SampleRequest(n_frames=50), window=24, overlap=24)
    with pytest.raises(ValueError, match="music"):
        _drain(generate_long(model, schedule, unit_normalizer,
                             SampleRequest(n_frames=70, music=np.zeros((20, 80), np.float32), settings=RequestSettings(steps=2)),
                             window=24, overlap=8))
    with pytest.raises(ValueError, match="constraint"):
        generate_long(model, schedule, unit_normalizer,
                      SampleRequest(n_frames=70, constraint=Constraint.keyframes(np.zeros((60, J, 3)), [0])))
