"""Rigid bones: every predicted motion rebuilt with one length per bone, pins untouched."""
import numpy as np
import pytest
import torch
from diffusion_fakes import GaussianDenoiser

from core.diffusion import Constraint, SampleRequest, sample
from core.diffusion.rigid import Rigidifier, bone_lengths, rebuild, validate_parents
from core.motion_repr import Normalizer
from core.request_settings import RequestSettings

PARENTS = (-1, 0, 1, 1)          # root, spine, two arms on the spine
J, N = 4, 24


def _lengths(p):
    return np.stack([np.linalg.norm(p[..., j, :] - p[..., PARENTS[j], :], axis=-1) for j in range(1, J)], -1)


def test_rebuild_keeps_directions_and_sets_lengths():
    rng = np.random.default_rng(0)
    pos = torch.as_tensor(rng.normal(size=(2, N, J, 3)))
    want = torch.tensor([[0.0, 0.5, 0.3, 0.2], [0.0, 1.0, 1.0, 1.0]], dtype=torch.float64)
    out = rebuild(pos, PARENTS, want)
    np.testing.assert_allclose(out[..., 0, :], pos[..., 0, :])                      # the root stays
    np.testing.assert_allclose(bone_lengths(out, PARENTS)[..., 1:],
                               want[:, None, 1:].expand(2, N, 3), atol=1e-12)
    for j in range(1, J):                                                           # directions kept
        d_in = pos[..., j, :] - pos[..., PARENTS[j], :]
        d_out = out[..., j, :] - out[..., PARENTS[j], :]
        cos = (d_in * d_out).sum(-1) / (d_in.norm(dim=-1) * d_out.norm(dim=-1))
        np.testing.assert_allclose(cos, 1.0, atol=1e-12)


def test_frames_with_pins_are_left_alone_and_lengths_come_from_full_pins():
    rng = np.random.default_rng(1)
    pos = torch.as_tensor(rng.normal(size=(1, N, J, 3)))
    pinned = np.zeros(N, bool)
    pinned[[3, 9]] = True
    ref = rng.normal(size=(1, 2, J, 3))
    rig = Rigidifier(PARENTS, N, pinned_any=pinned, reference=ref)
    out = rig(pos)
    np.testing.assert_array_equal(out[0, [3, 9]], pos[0, [3, 9]])
    target = np.median(_lengths(ref[0]), axis=0)
    free = np.flatnonzero(~pinned)
    np.testing.assert_allclose(_lengths(out[0, free].numpy()), np.broadcast_to(target, (len(free), 3)), atol=1e-12)


def test_parents_are_validated():
    assert validate_parents(np.array(PARENTS), J) == PARENTS
    with pytest.raises(ValueError, match="lists 3 joints but the model has 4"):
        validate_parents((-1, 0, 1), J)
    with pytest.raises(ValueError, match="before its child"):
        validate_parents((-1, 2, 0, 1), J)
    with pytest.raises(ValueError, match="root"):
        validate_parents((0, 0, 1, 1), J)


@pytest.fixture
def model(schedule):
    return GaussianDenoiser(schedule, mu=[0.0] * 3 * J, var=[0.5] * 3 * J)


def test_sampling_with_rigid_bones_gives_constant_lengths_and_exact_pins(model, schedule):
    norm = Normalizer(np.zeros(3 * J), np.full(3 * J, 0.3))
    loose = sample(model, schedule, norm, SampleRequest(n_frames=N, settings=RequestSettings(steps=8, seed=2))).positions[0]
    assert _lengths(loose).std(axis=0).max() > 0.05                   # the model alone stretches its bones
    r = sample(model, schedule, norm, SampleRequest(n_frames=N, rigid_parents=PARENTS, settings=RequestSettings(steps=8, seed=2)))
    assert _lengths(r.positions[0]).std(axis=0).max() < 1e-5
    keys = np.random.default_rng(3).normal(size=(N, J, 3)) * 0.3
    c = Constraint.keyframes(keys, [0, 12]).merge(Constraint.joints(keys, [2], frames=[20]))
    r = sample(model, schedule, norm, SampleRequest(n_frames=N, rigid_parents=PARENTS, constraint=c, settings=RequestSettings(steps=8, seed=2, enforcement="propagate")))
    p = r.positions[0]
    np.testing.assert_allclose(p[[0, 12]], keys[[0, 12]], atol=1e-5)
    np.testing.assert_allclose(p[20, 2] - p[20, 0], keys[20, 2] - keys[20, 0], atol=1e-5)
    free = np.setdiff1d(np.arange(N), [0, 12, 20])
    target = np.median(_lengths(keys[[0, 12]]), axis=0)                # the pinned poses' skeleton
    np.testing.assert_allclose(_lengths(p[free]), np.broadcast_to(target, (len(free), 3)), atol=1e-4)
