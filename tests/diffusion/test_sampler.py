import numpy as np
import pytest
import torch
from diffusion_fakes import ConditionProbe, GaussianDenoiser

from core.diffusion import Constraint, SampleRequest, guided_eps, plan_guidance, sample, sample_stream
from core.motion_repr import Normalizer, features_to_positions
from core.names import ENFORCEMENTS, SCHEDULERS
from core.request_settings import RequestSettings

N, J = 16, 2


@pytest.fixture
def model(schedule):
    return GaussianDenoiser(schedule, mu=[0.3, -0.2, 0.1, 0.5, 0.0, -0.4], var=[0.5] * 6)


def _motion(seed=0, n=N):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(n, J, 3)) + np.array([0.0, 1.0, 0.0])


def _req(**kw):
    """A request of N frames and 8 steps; the keywords of RequestSettings go into its settings."""
    kw.setdefault("n_frames", N)
    settings, rest = RequestSettings.split({"steps": 8, **kw})
    return SampleRequest(settings=RequestSettings(**settings), **rest)


def test_result_shapes_and_determinism(model, schedule, skewed_normalizer):
    steps = []
    r = sample(model, schedule, skewed_normalizer, _req(candidates=3, seed=5), progress=steps.append)
    assert r.positions.shape == (3, N, J, 3) and r.positions.dtype == np.float32
    assert r.features.shape == (3, N, 3 * J) and r.n_steps == 8 == len(steps) and r.seed == 5
    np.testing.assert_allclose(features_to_positions(r.features), r.positions, atol=1e-6)
    assert [s.index for s in steps] == list(range(8)) and all(s.total == 8 for s in steps)
    assert steps[0].t == schedule.T - 1 and steps[0].preview.shape == (3, N, J, 3)
    assert steps[0].sample.shape == (3, 3 * J, N)
    again = sample(model, schedule, skewed_normalizer, _req(candidates=3, seed=5))
    np.testing.assert_array_equal(again.positions, r.positions)
    other = sample(model, schedule, skewed_normalizer, _req(candidates=3, seed=6))
    assert np.abs(other.positions - r.positions).mean() > 0.1
    assert np.abs(r.positions[0] - r.positions[1]).mean() > 0.1       # candidates are distinct
    # candidate k of a seed does not depend on how many were drawn with it
    one = sample(model, schedule, skewed_normalizer, _req(candidates=1, seed=5))
    two = sample(model, schedule, skewed_normalizer, _req(candidates=2, seed=5))
    np.testing.assert_allclose(one.positions[0], r.positions[0], atol=1e-5)
    np.testing.assert_allclose(two.positions[1], r.positions[1], atol=1e-5)


@pytest.mark.parametrize("name", SCHEDULERS)
def test_every_sampler_reproduces_the_data_distribution(schedule, name):
    """Normalised data N(mu, var) per channel; the samples, in world features, follow mean + std * N(mu, var)."""
    mu, var = np.array([0.3, -0.2, 0.1, 0.5, 0.0, -0.4]), 0.5
    model = GaussianDenoiser(schedule, mu=mu, var=[var] * 6)
    norm = Normalizer(np.arange(6) * 0.1, np.linspace(0.5, 2, 6))
    steps = {"ddpm": 1000, "ddim": 100}.get(name, 30)    # ancestral needs all T; DDIM is first order
    r = sample(model, schedule, norm, _req(n_frames=4, candidates=200, sampler=name, steps=steps))
    z = (r.features.reshape(-1, 6) - norm.mean) / norm.std
    np.testing.assert_allclose(z.mean(0), mu, atol=0.12)
    np.testing.assert_allclose(z.std(0), np.sqrt(var), atol=0.08)


def _pins():
    target = _motion(1)
    c = Constraint.keyframes(target, [0, 7, 15]).merge(Constraint.joints(target, [1], frames=[3, 4, 5]))
    return target, c


@pytest.mark.parametrize("enforcement", ENFORCEMENTS)
@pytest.mark.parametrize("name", ["ddim", "dpmpp", "ddpm"])
def test_pins_are_exact_for_every_enforcement(model, schedule, skewed_normalizer, enforcement, name):
    target, c = _pins()
    steps = []
    r = sample(model, schedule, skewed_normalizer,
               _req(candidates=2, constraint=c, enforcement=enforcement, sampler=name), progress=steps.append)
    for k in range(2):
        np.testing.assert_allclose(r.positions[k, [0, 7, 15]], target[[0, 7, 15]], atol=1e-5, rtol=0)
        rel = r.positions[k, 3:6, 1] - r.positions[k, 3:6, 0]          # root-relative pin of joint 1
        np.testing.assert_allclose(rel, target[3:6, 1] - target[3:6, 0], atol=1e-5, rtol=0)
    assert np.abs(r.positions[:, 3:6, 0] - target[3:6, 0]).max() > 0.05  # ...while its root moves freely
    assert np.abs(r.positions[:, 1:7] - target[1:7]).mean() > 0.1         # unpinned frames are generated
    np.testing.assert_allclose(steps[2].preview[:, 7], np.broadcast_to(target[7], (2, J, 3)), atol=1e-5)


@pytest.mark.parametrize("enforcement", ENFORCEMENTS)
def test_imputation_pulls_neighbours_and_stays_exact_when_stopped_early(schedule, unit_normalizer, enforcement):
    from diffusion_fakes import GPDenoiser
    model = GPDenoiser(schedule, lengthscale=3.0)
    target = np.zeros((N, J, 3))
    target[8] = 3.0                                                     # a far keyframe at frame 8
    c = Constraint.keyframes(target, [8])
    full = sample(model, schedule, unit_normalizer, _req(constraint=c, enforcement=enforcement, steps=20,
                                                          candidates=8))
    assert full.positions[:, 7].mean() > 1.5                             # smooth prior: neighbours follow
    early = sample(model, schedule, unit_normalizer, _req(constraint=c, enforcement=enforcement, steps=20,
                                                           candidates=8, impute_until=0.3))
    np.testing.assert_allclose(early.positions[:, 8], np.broadcast_to(target[8], (8, J, 3)), atol=1e-5, rtol=0)


def test_closing_the_stream_cancels_and_restores_train_mode(model, schedule, unit_normalizer):
    model.train()
    gen = sample_stream(model, schedule, unit_normalizer, _req(steps=10))
    for _ in range(3):
        step = next(gen)
        assert not model.training                                       # sampling runs in eval mode
    gen.close()
    assert model.training and len(model.calls) == 3
    with pytest.raises(StopIteration):
        next(gen)
    assert step.index == 2


def test_warm_start_runs_the_tail_of_the_schedule_and_stays_close(model, schedule, unit_normalizer):
    start = _motion(2)
    runs = {}
    for s in (0.1, 0.25, 1.0):
        steps = []
        r = sample(model, schedule, unit_normalizer, _req(steps=20, sampler="ddim", warm_start=start,
                                                           warm_strength=s), progress=steps.append)
        assert r.n_steps == len(steps) == round(20 * s)
        runs[s] = r
        assert abs(steps[0].t - s * schedule.T) <= schedule.T / 20
    d = {s: np.abs(r.positions[0] - start).mean() for s, r in runs.items()}
    assert d[0.1] < d[0.25] < d[1.0] and d[0.1] < 0.35 * d[1.0]


def test_guidance_arithmetic_and_batching():
    probe = ConditionProbe()
    x = torch.zeros(2, 3, 4)
    t = torch.zeros(2, dtype=torch.long)
    music, text, mask = torch.zeros(2, 5, 80), torch.zeros(2, 3, 384), torch.ones(2, 3, dtype=torch.bool)
    cases = [  # (music?, text?, w_m, w_t) -> (passes, eps)
        ((True, True, 2.0, 3.0), 3, 1 + 2.0 * 10 + 3.0 * 100),
        ((True, False, 2.5, 9.0), 2, 1 + 2.5 * 10),
        ((False, True, 9.0, 0.0), 1, 1),                   # text weight 0: unconditional, no text pass
        ((True, True, 0.0, 2.0), 2, 1 + 2.0 * 100),        # music weight 0: no music pass
        ((True, True, 1.0, 1.0), 1, 111),                  # both plain: one joint pass
        ((True, True, 1.0, 2.0), 2, 11 + 2.0 * 100),       # music plain in both passes, text guided
        ((False, False, 2.0, 2.0), 1, 1),
    ]
    for (m, tx, wm, wt), passes, value in cases:
        plan = plan_guidance(m, tx, wm, wt)
        eps, _ = guided_eps(probe, x, t, plan, music if m else None, text if tx else None, mask if tx else None)
        assert probe.calls[-1]["b"] == 2 * passes, (m, tx, wm, wt)
        torch.testing.assert_close(eps, torch.full_like(x, float(value)))


def test_sampler_makes_one_batched_pass_per_step_and_passes_attention_through(schedule, unit_normalizer):
    probe = ConditionProbe()
    music = np.zeros((20, 80), np.float32)
    text = (np.zeros((4, 384), np.float32), np.array([True, True, True, False]))
    steps = []
    sample(probe, schedule, unit_normalizer, _req(steps=5, candidates=2, music=music, text=text,
                                                   guidance_music=2.5, guidance_text=2.5,
                                                   capture_attention=True), progress=steps.append)
    assert [c["b"] for c in probe.calls] == [6] * 5
    assert probe.calls[0]["music"].shape == (6, 20, 80) and probe.calls[0]["text"].shape == (6, 4, 384)
    # the reported capture is the music pass's (rows of candidates 0 and 1 of that pass)
    assert steps[0].attention["who"].tolist() == [10.0, 10.0]
    # the defaults: plain on the music, guided on a prompt: two passes
    probe.calls.clear()
    sample(probe, schedule, unit_normalizer, _req(steps=1, music=music, text=text))
    assert [c["b"] for c in probe.calls] == [2]         # one candidate, two rows
    steps = []
    sample(probe, schedule, unit_normalizer, _req(steps=2, text=text, capture_attention=True), progress=steps.append)
    assert steps[0].attention["who"].tolist() == [100.0]
    steps = []
    sample(probe, schedule, unit_normalizer, _req(steps=2), progress=steps.append)
    assert steps[0].attention is None


def test_guide_until_runs_the_late_steps_as_one_pass_with_every_condition_on(schedule, unit_normalizer):
    probe = ConditionProbe()
    music = np.zeros((20, 80), np.float32)
    text = (np.zeros((4, 384), np.float32), np.array([True, True, True, False]))
    steps = []
    sample(probe, schedule, unit_normalizer, _req(steps=5, candidates=2, music=music, text=text, guide_until=0.3,
                                                   capture_attention=True), progress=steps.append)
    # ceil(0.3 * 5) = 2 guided steps (text guided: two passes of two candidates), then one pass of two rows
    assert [c["b"] for c in probe.calls] == [4, 4, 2, 2, 2]
    late = probe.calls[-1]
    assert not late["drop_music"].any() and not late["drop_text"].any()
    assert late["music"].shape == (2, 20, 80) and late["text"].shape == (2, 4, 384)
    assert steps[-1].attention["who"].tolist() == [110.0, 110.0]      # the one pass sees music and text
    # the guided steps are the noisiest ones
    assert probe.calls[0]["t"][0] > probe.calls[2]["t"][0]
    # 0: no step guided; without a guided modality the knob changes nothing
    probe.calls.clear()
    sample(probe, schedule, unit_normalizer, _req(steps=3, music=music, text=text, guide_until=0.0))
    assert [c["b"] for c in probe.calls] == [1, 1, 1]
    probe.calls.clear()
    sample(probe, schedule, unit_normalizer, _req(steps=3, music=music, guide_until=0.0))
    assert [c["b"] for c in probe.calls] == [1, 1, 1] and not probe.calls[0]["drop_music"].any()


@pytest.mark.parametrize("field,kw", [
    ("music", dict(music=np.zeros((10, 81)))),
    ("text", dict(text=(np.zeros((3, 384)), np.zeros(4, bool)))),
    ("constraint", dict(constraint=Constraint.keyframes(np.zeros((N + 1, J, 3)), [0]))),
    ("constraint", dict(constraint=Constraint.keyframes(np.zeros((N, J + 1, 3)), [0]))),
    ("steps", dict(steps=0)),
    ("sampler", dict(sampler="euler")),
    ("enforcement", dict(enforcement="inpaint")),
    ("warm_start", dict(warm_start=np.zeros((N, 5, 3)))),
    ("candidates", dict(candidates=0)),
    ("n_frames", dict(n_frames=0)),
])
def test_bad_requests_name_the_field(model, schedule, unit_normalizer, field, kw):
    with pytest.raises(ValueError, match=field):
        sample_stream(model, schedule, unit_normalizer, _req(**kw))   # raised at once, not on the first step


def test_constraint_builders_and_errors():
    p = _motion(0)
    c = Constraint.seed_frames(p, 4)
    assert c.mask[:4].all() and not c.mask[4:].any()
    m = c.merge(Constraint.keyframes(p + 1, [3, 10]))
    assert m.mask[10].all() and np.allclose(m.values[3], p[3] + 1) and np.allclose(m.values[0], p[0])
    with pytest.raises(ValueError, match="outside"):
        Constraint.keyframes(p, [N])
    with pytest.raises(ValueError, match="joints"):
        Constraint.joints(p, [J])
    bad = p.copy()
    bad[2, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        Constraint.joints(bad, [1], frames=[2])     # its root is needed for the root-relative value


def test_real_unet_samples_with_music_text_pins_and_attention(schedule):
    unet = pytest.importorskip("core.model")
    torch.manual_seed(0)
    cfg = unet.UNetConfig(n_features=66, base_channels=8, channel_mults=(1, 1, 1, 1), time_embed_dim=16,
                          context_dim=16, n_heads=2, music_dim=80, text_dim=384)
    model = unet.MoFusionUNet(cfg)
    norm = Normalizer(np.zeros(66), np.full(66, 0.5))
    rng = np.random.default_rng(0)
    target = rng.normal(size=(12, 22, 3))
    req = SampleRequest(n_frames=12, music=rng.normal(size=(13, 80)).astype(np.float32), text=(rng.normal(size=(3, 384)).astype(np.float32), np.array([True, True, False])), constraint=Constraint.keyframes(target, [0, 11]), capture_attention=True, settings=RequestSettings(steps=3, candidates=2))
    steps = []
    r = sample(model, schedule, norm, req, progress=steps.append)
    assert r.positions.shape == (2, 12, 22, 3) and np.isfinite(r.positions).all()
    np.testing.assert_allclose(r.positions[:, [0, 11]], np.broadcast_to(target[[0, 11]], (2, 2, 22, 3)), atol=1e-5)
    cap = steps[-1].attention
    assert isinstance(cap, unet.AttentionCapture)
    assert all(v.shape[0] == 2 for v in cap.maps.values())            # the conditional pass's rows only
    assert cap.music_attention().shape[1] == 13


def test_edits_far_from_the_origin_are_solved_at_the_origin_and_moved_back():
    """Keyframes 40 m away: the sampler solves the request where the model was trained (x = z = 0 at the first
    pinned root) and moves the result back; pins stay exact and the free frames follow the move exactly."""
    import numpy as np

    from core.diffusion import Constraint, NoiseSchedule, SampleRequest, sample
    from core.diffusion.sampler import horizontal_offset
    from core.model import MoFusionUNet, UNetConfig
    from core.motion_repr import Normalizer, positions_to_features
    from core.testing import rest_pose
    torch.manual_seed(0)
    model = MoFusionUNet(UNetConfig(n_features=66, base_channels=8, channel_mults=(1, 1, 2, 2), time_embed_dim=16,
                                    context_dim=16, n_heads=2, dropout=0.0, music_dim=0, text_dim=0))
    ref = np.repeat(rest_pose()[None], 32, axis=0).astype(np.float64)
    norm = Normalizer(positions_to_features(ref).mean(0), np.full(66, 0.3))
    far = ref + np.array([40.0, 0.0, -25.0])
    frames = [0, 31]
    near_req = SampleRequest(n_frames=32, constraint=Constraint.keyframes(ref, frames), settings=RequestSettings(steps=3, sampler="ddim"))
    far_req = SampleRequest(n_frames=32, constraint=Constraint.keyframes(far, frames), settings=RequestSettings(steps=3, sampler="ddim"))
    np.testing.assert_allclose(horizontal_offset(far_req), [40.0, 0.0, -25.0])
    near = sample(model, NoiseSchedule(), norm, near_req).positions[0]
    got = sample(model, NoiseSchedule(), norm, far_req).positions[0]
    assert np.abs(got[frames] - far[frames]).max() < 1e-5
    np.testing.assert_allclose(got - np.array([40.0, 0.0, -25.0]), near, atol=2e-5)


class _PinProbe(torch.nn.Module):
    """A ``pin_input`` model that records the pins it is shown and predicts zero noise."""

    def __init__(self):
        super().__init__()
        self.cfg = type("Cfg", (), {"pin_input": True})()
        self.calls = []

    def forward(self, x, t, music=None, text=None, text_mask=None, drop_music=None, drop_text=None,
                pin_values=None, pin_mask=None):
        self.calls.append(dict(b=x.shape[0], values=pin_values, mask=pin_mask))
        return torch.zeros_like(x)


def test_a_pin_input_model_is_shown_the_normalised_pins_in_every_pass(schedule, skewed_normalizer):
    motion = _motion(4)
    probe = _PinProbe()
    c = Constraint.keyframes(motion, [0, 7, 15])
    music = np.random.default_rng(0).normal(size=(20, 80)).astype(np.float32)
    sample(probe, schedule, skewed_normalizer, _req(constraint=c, candidates=2, music=music, guidance_music=2.0),
           "cpu")
    assert len(probe.calls) == 8
    off = np.array([motion[0, 0, 0], 0.0, motion[0, 0, 2]])        # solved standing at x = z = 0, moved back
    want = torch.as_tensor(skewed_normalizer.normalize(c.translated(-off).features()), dtype=torch.float32).T
    fmask = torch.as_tensor(c.feature_mask().T)
    for call in probe.calls:
        assert call["b"] == 4 and call["mask"].shape == (4, 6, N)            # 2 candidates x 2 guidance passes
        assert torch.equal(call["mask"], fmask.expand(4, -1, -1))
        torch.testing.assert_close(call["values"][:, fmask], want[fmask].expand(4, -1), atol=1e-5, rtol=0)
        assert (call["values"][:, ~fmask] == 0).all()
    free = _PinProbe()
    sample(free, schedule, skewed_normalizer, _req(), "cpu")                # no pins: nothing passed
    assert all(call["mask"] is None for call in free.calls)
