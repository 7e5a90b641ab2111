"""A model folder with an in-betweener joins whole-pose keys from its estimate: the diffusion re-noises it to
``inbetween_strength`` and adds the texture; every other request, and a folder without one, is as before."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from core.constraints import Constraint
from core.diffusion import make_scheduler
from core.io.inbetweener_file import save_inbetweener
from core.model.inbetweener import Inbetweener, InbetweenerConfig
from core.pipeline import Pipeline
from core.testing import make_tiny_checkpoint, rest_pose


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    d = tmp_path_factory.mktemp("with_ib")
    make_tiny_checkpoint(d, music=False, text=False)
    torch.manual_seed(0)
    cfg = InbetweenerConfig(n_features=66, width=16, dilations=(1, 2, 4))
    net = Inbetweener(cfg)
    with torch.no_grad():
        net.out[-1].weight.normal_(0, 0.05)          # a residual that is not zero, as after training
    import json
    norm = json.loads((d / "config.json").read_text())["normalization"]
    save_inbetweener(d, net.state_dict(), {"model": cfg.to_dict(), "normalization": norm, "fps": 30.0})
    return d


def _dance(n=48):
    t = np.arange(n)[:, None, None]
    p = np.repeat(rest_pose()[None], n, axis=0) + 0.05 * np.sin(t / 5.0 + np.arange(22)[None, :, None])
    p[..., 0] += np.linspace(0, 1.0, n)[:, None]      # walks a metre along x
    return p


def test_whole_pose_keys_at_both_ends_get_the_estimate_exact_at_the_keys(folder):
    pipe = Pipeline.from_checkpoint(folder, threads=1)
    assert pipe.inbetweener is not None
    real = _dance()
    keys = [0, 12, 24, 36, 47]
    est = pipe.most_likely_inbetween(Constraint.keyframes(real, keys))
    assert est.shape == real.shape
    np.testing.assert_allclose(est[keys], real[keys], atol=1e-6)
    # the same keys elsewhere on the floor: the same in-between, moved with them
    moved = pipe.most_likely_inbetween(Constraint.keyframes(real + np.array([3.0, 0.0, -2.0]), keys))
    np.testing.assert_allclose(moved - np.array([3.0, 0.0, -2.0]), est, atol=1e-4)
    # candidates with their own keys: one estimate each
    both = np.stack([real, real + np.array([1.0, 0.0, 0.0])])
    est2 = pipe.most_likely_inbetween(Constraint(Constraint.keyframes(real, keys).mask, both))
    assert est2.shape == both.shape
    np.testing.assert_allclose(est2[0], est, atol=1e-4)


@pytest.mark.parametrize("make", [
    lambda r: Constraint.seed_frames(r, 10),                                  # a forecast: no key at the end
    lambda r: Constraint.joints(r, [0, 15], frames=[0, 47]),                  # joint pins, not whole poses
    lambda r: Constraint.keyframes(r, list(range(48))),                       # nothing left to in-between
], ids=["seed", "joints", "all-keyed"])
def test_other_pins_are_left_to_the_diffusion_model(folder, make):
    pipe = Pipeline.from_checkpoint(folder, threads=1)
    c = make(_dance())
    assert pipe.most_likely_inbetween(c) is None
    assert pipe.request(48, constraint=c).inbetween is None


def test_the_first_candidate_is_the_estimate_and_the_others_vary_around_it(folder):
    pipe = Pipeline.from_checkpoint(folder, threads=1)
    real = _dance()
    keys = [0, 16, 32, 47]
    c = Constraint.keyframes(real, keys)
    est = pipe.most_likely_inbetween(c)
    req = pipe.request(48, constraint=c, steps=10, inbetween_strength=0.3, candidates=3, plant_feet=False)
    np.testing.assert_allclose(req.inbetween, est)
    assert req.warm_start is None
    result = pipe.sample(req)
    # the diffusion on top of the estimate: the steps at or below 30 % of the schedule's noise
    steps = make_scheduler(req.settings.sampler, pipe.schedule, 10).timesteps.numpy()
    assert result.n_steps == int((steps <= 0.3 * (pipe.schedule.T - 1) + 0.5).sum()) < 10
    assert result.positions.shape == (3, 48, 22, 3)
    # the most likely in-between, on the keys' bones (core.character)
    from core.character import bone_lengths
    from core.diffusion.sampler import on_character
    np.testing.assert_allclose(result.positions[0], on_character(est[None], pipe.character, c)[0], atol=1e-5)
    key_bones = np.median(bone_lengths(real[keys], pipe.skeleton.parents), axis=0)
    free_bones = bone_lengths(result.positions[0][[f for f in range(48) if f not in keys]], pipe.skeleton.parents)
    np.testing.assert_allclose(free_bones, np.broadcast_to(key_bones, free_bones.shape), atol=1e-4)
    assert result.inbetween_by == pipe.inbetween_choice[0] and result.inbetween_by in ("in-betweener", "hermite",
                                                                                         "linear")
    np.testing.assert_allclose(result.positions[:, keys], np.broadcast_to(real[keys], (3, 4, 22, 3)), atol=1e-4)
    free = [f for f in range(48) if f not in keys]
    assert np.abs(result.positions[1, free] - result.positions[2, free]).max() > 1e-3    # textured, each its own
    # one candidate: the estimate alone, no diffusion step; the feet cleanup on by default
    one = pipe.sample(pipe.request(48, constraint=c, steps=10))
    assert one.n_steps == 0 and one.positions.shape == (1, 48, 22, 3)
    np.testing.assert_allclose(one.positions[0][keys], real[keys], atol=1e-4)
    # strength 1: the diffusion model alone, from noise
    alone = pipe.request(48, constraint=c, steps=10, inbetween_strength=1.0)
    assert alone.inbetween is None and pipe.sample(alone).n_steps == 10
    # a warm start the caller gives wins
    given = pipe.request(48, constraint=c, warm_start=real)
    assert given.warm_start is real and given.inbetween is None


def test_a_folder_without_an_inbetweener_samples_as_before(tmp_path):
    make_tiny_checkpoint(tmp_path, music=False, text=False)
    pipe = Pipeline.from_checkpoint(tmp_path, threads=1)
    c = Constraint.keyframes(_dance(), [0, 16, 32, 47])
    assert pipe.inbetweener is None and pipe.most_likely_inbetween(c) is None
    assert pipe.request(48, constraint=c).inbetween is None


def test_keys_inside_the_dance_get_two_passes_the_estimate_between_them(folder):
    """Free frames before the first key and after the last: the diffusion makes the whole dance, then runs
    again from it with the estimate between the keys."""
    pipe = Pipeline.from_checkpoint(folder, threads=1)
    real = _dance()
    keys = [8, 20, 32, 40]
    c = Constraint.keyframes(real, keys)
    est = pipe.most_likely_inbetween(c)
    assert np.isnan(est[:8]).all() and np.isnan(est[41:]).all() and not np.isnan(est[8:41]).any()
    np.testing.assert_allclose(est[keys], real[keys], atol=1e-6)
    # the span alone, keyed at its ends, gives the same estimate there
    span = pipe.most_likely_inbetween(Constraint.keyframes(real[8:41], [k - 8 for k in keys]))
    np.testing.assert_allclose(est[8:41], span, atol=1e-4)
    req = pipe.request(48, constraint=c, steps=10, inbetween_strength=0.3, candidates=2)
    assert req.warm_start is None
    np.testing.assert_allclose(req.inbetween, est)              # NaN where est is NaN
    steps = []
    result = pipe.sample(req, progress=steps.append)
    second = int((make_scheduler(req.settings.sampler, pipe.schedule, 10).timesteps.numpy()
                  <= 0.3 * (pipe.schedule.T - 1) + 0.5).sum())     # the steps below 30 % of the noise
    assert 0 < second < 10
    assert result.n_steps == 10 + second and len(steps) == 10 + second    # from noise, then from the joined dance
    assert result.positions.shape == (2, 48, 22, 3)
    np.testing.assert_allclose(result.positions[:, keys], np.broadcast_to(real[keys], (2, 4, 22, 3)), atol=1e-4)
