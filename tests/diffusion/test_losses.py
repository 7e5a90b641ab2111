import numpy as np
import pytest
import torch
from diffusion_fakes import fk
from torch import nn

from core.diffusion import (
    LossConfig,
    NoiseSchedule,
    loss_breakdown,
    loss_denoise,
    loss_foot,
    loss_reconstruction,
    loss_skeleton,
    loss_symmetry,
    to_positions,
    training_loss,
)
from core.motion_repr import Normalizer, features_to_positions, positions_to_features
from core.skeleton import SMPL22


def _t(p):
    return torch.as_tensor(np.asarray(p), dtype=torch.float32)[None]


def test_rigid_symmetric_motion_has_zero_skeleton_and_symmetry_loss(rigid_motion):
    pos = rigid_motion[0]
    assert np.ptp(pos[..., 0]) > 0.3          # it really moves
    assert loss_skeleton(_t(pos), SMPL22).item() < 1e-10
    assert loss_symmetry(_t(pos), SMPL22).item() < 1e-6


def test_stretching_bone_raises_skeleton_loss_by_its_variance(rigid_motion):
    _, rot, root, off = rigid_motion
    n = rot.shape[0]
    scale = np.linspace(1.0, 1.5, n)
    offs = np.broadcast_to(off, (n, 22, 3)).copy()
    knee = SMPL22.index("left_knee")
    offs[:, knee] *= scale[:, None]
    pos = fk(rot, offs, root)
    length = np.linalg.norm(off[knee]) * scale
    expected = length.var() / len(SMPL22.bones)
    assert loss_skeleton(_t(pos), SMPL22).item() == pytest.approx(expected, rel=1e-3)
    # stretched on one side only: asymmetric too
    assert loss_symmetry(_t(pos), SMPL22).item() > 1e-3


def test_asymmetric_but_rigid_skeleton_raises_only_symmetry_loss(rigid_motion):
    _, rot, root, off = rigid_motion
    off = off.copy()
    knee = SMPL22.index("left_knee")
    off[knee] *= 1.2
    pos = fk(rot, off, root)
    assert loss_skeleton(_t(pos), SMPL22).item() < 1e-10
    expected = 0.2 * np.linalg.norm(off[knee] / 1.2) / len(SMPL22.symmetric_bone_pairs)
    assert loss_symmetry(_t(pos), SMPL22).item() == pytest.approx(expected, rel=1e-3)


def test_reconstruction_and_denoise_terms():
    g = torch.Generator().manual_seed(0)
    a, b = torch.randn(2, 5, 22, 3, generator=g), torch.randn(2, 5, 22, 3, generator=g)
    torch.testing.assert_close(loss_reconstruction(a, b), ((a - b) ** 2).mean(dim=(1, 2, 3)))
    assert loss_reconstruction(a, a).abs().max().item() == 0
    e = torch.randn(3, 4, 5, generator=g)
    torch.testing.assert_close(loss_denoise(e, e * 0), (e ** 2).mean(dim=(1, 2)))


def test_foot_sliding_counts_only_planted_ground_truth_feet(rigid_motion):
    n = 10
    gt = np.zeros((n, 22, 3))
    gt[:, :, 1] = 1.0
    feet = list(SMPL22.foot_joints)
    gt[:, feet, 1] = 0.0                           # feet on the floor, still
    slide = gt.copy()
    slide[:, feet, 0] += np.arange(n)[:, None] * 0.02   # predicted feet slide 2 cm per frame
    lifted = gt.copy()
    lifted[:, feet, 1] = np.arange(n)[:, None] * 0.3    # ground truth lifts off: not planted after frame 0
    gt_t, slide_t = _t(gt), _t(slide)
    assert loss_foot(gt_t, gt_t, SMPL22).item() == 0
    assert loss_foot(slide_t, gt_t, SMPL22).item() == pytest.approx(0.02 ** 2, rel=1e-4)
    assert loss_foot(slide_t, _t(lifted), SMPL22).item() == pytest.approx(0.02 ** 2, rel=1e-4)  # frame 0 only
    moving = gt.copy()
    moving[:, feet, 2] += np.arange(n)[:, None] * 0.05  # the ground-truth foot moves fast: no contact at all
    assert loss_foot(slide_t, _t(moving), SMPL22).item() == 0


class _Linear(nn.Module):
    def __init__(self, c):
        super().__init__()
        self.conv = nn.Conv1d(c, c, 1)
        self.seen = []

    def forward(self, x, t, music=None, text=None, text_mask=None, drop_music=None, drop_text=None,
                capture_attention=False):
        self.seen.append(dict(music=music, text=text, drop_music=drop_music, drop_text=drop_text, t=t))
        return self.conv(x)


def _batch(rigid_motion, b=4, music=True, text=True):
    pos = rigid_motion[0]
    feats = positions_to_features(np.stack([pos + i * 0.01 for i in range(b)])).astype(np.float32)
    batch = dict(motion=torch.from_numpy(feats), has_music=torch.tensor([True, False] * (b // 2)),
                 has_text=torch.tensor([True, True] + [False] * (b - 2)))
    batch["music"] = torch.randn(b, 13, 80) if music else None
    batch["text"] = torch.randn(b, 5, 384) if text else None
    batch["text_mask"] = torch.ones(b, 5, dtype=torch.bool) if text else None
    norm = Normalizer.fit(feats)
    return batch, norm


def test_kinematic_weight_is_abar_per_sample(rigid_motion, schedule):
    batch, norm = _batch(rigid_motion)
    model = _Linear(66)
    t = torch.tensor([0, 300, 700, 999])
    noise = torch.randn(4, 66, 12, generator=torch.Generator().manual_seed(1))
    cfg = LossConfig(lambda_s=4.0, lambda_a=0.5, lambda_m=2.0, lambda_f=3.0, use_foot=True)
    x0 = norm.normalize(batch["motion"]).transpose(1, 2)
    x_t = schedule.q_sample(x0, t, noise)
    with torch.no_grad():
        eps_hat = model(x_t, t)
        terms = loss_breakdown(noise, eps_hat, x_t, t, features_to_positions(batch["motion"]), schedule, norm,
                               SMPL22, cfg)
        # the same terms computed independently from M0_hat
        pos_hat = to_positions(schedule.predict_x0(x_t, t, eps_hat), norm)
        gt = features_to_positions(batch["motion"])
        kin = (4.0 * loss_skeleton(pos_hat, SMPL22) + 0.5 * loss_symmetry(pos_hat, SMPL22)
               + 2.0 * loss_reconstruction(pos_hat, gt) + 3.0 * loss_foot(pos_hat, gt, SMPL22))
    abar = schedule.alphas_cumprod[t].float()
    torch.testing.assert_close(terms["weight"], abar)
    torch.testing.assert_close(terms["total"], loss_denoise(noise, eps_hat) + abar * kin, rtol=1e-5, atol=1e-6)
    assert (terms["kinematic"] > 0).all()
    # the noisiest sample's kinematic share nearly vanishes, the cleanest keeps it whole
    share = (terms["total"] - terms["da"]) / terms["kinematic"]
    assert share[0].item() == pytest.approx(abar[0].item(), rel=1e-3) and share[-1].item() < 1e-4

    loss, report = training_loss(model, batch, schedule, norm, SMPL22, cfg, t=t, noise=noise)
    assert loss.item() == pytest.approx(terms["total"].mean().item(), rel=1e-5)
    assert {"da", "s", "a", "m", "f", "weight", "kinematic", "loss"} <= set(report)


def test_training_loss_condition_dropout(rigid_motion, schedule):
    batch, norm = _batch(rigid_motion, b=4)
    model = _Linear(66)
    g = torch.Generator().manual_seed(0)
    training_loss(model, batch, schedule, norm, SMPL22, LossConfig(p_drop_music=0, p_drop_text=0), g)
    seen = model.seen[-1]
    assert torch.equal(seen["drop_music"], ~batch["has_music"])      # lacking a modality: always dropped
    assert torch.equal(seen["drop_text"], ~batch["has_text"])
    training_loss(model, batch, schedule, norm, SMPL22, LossConfig(p_drop_music=1, p_drop_text=1), g)
    assert model.seen[-1]["drop_music"].all() and model.seen[-1]["drop_text"].all()
    big, norm = _batch(rigid_motion, b=400)
    big["has_music"][:] = True
    training_loss(model, big, schedule, norm, SMPL22, LossConfig(p_drop_music=0.25, p_drop_text=0.1), g)
    frac = model.seen[-1]["drop_music"].float().mean().item()
    assert 0.17 < frac < 0.33
    t = model.seen[-1]["t"]
    assert t.min() >= 0 and t.max() < schedule.T and t.unique().numel() > 100   # uniform over 0..T-1
    nomusic, norm = _batch(rigid_motion, music=False, text=False)
    _, report = training_loss(model, nomusic, schedule, norm, SMPL22, LossConfig(), g)
    assert model.seen[-1]["music"] is None and model.seen[-1]["drop_music"] is None
    assert report["drop_music"] == 1.0


def test_training_loss_is_seeded_and_differentiable(rigid_motion, schedule):
    batch, norm = _batch(rigid_motion)
    model = _Linear(66)
    l1, r1 = training_loss(model, batch, schedule, norm, SMPL22, LossConfig(), torch.Generator().manual_seed(7))
    l2, r2 = training_loss(model, batch, schedule, norm, SMPL22, LossConfig(), torch.Generator().manual_seed(7))
    assert l1.item() == l2.item() and r1 == r2
    l1.backward()
    assert model.conv.weight.grad is not None and torch.isfinite(model.conv.weight.grad).all()
    assert model.conv.weight.grad.abs().sum() > 0


def test_training_loss_with_the_real_unet(rigid_motion, schedule):
    unet = pytest.importorskip("core.model")
    cfg = unet.UNetConfig(n_features=66, base_channels=8, channel_mults=(1, 1, 1, 1), time_embed_dim=16,
                          context_dim=16, n_heads=2, music_dim=80, text_dim=384)
    torch.manual_seed(0)
    model = unet.MoFusionUNet(cfg)
    batch, norm = _batch(rigid_motion)
    loss, report = training_loss(model, batch, schedule, norm, SMPL22, LossConfig(use_foot=True),
                                 torch.Generator().manual_seed(0))
    loss.backward()
    grads = [p.grad for p in model.parameters() if p.grad is not None]
    assert grads and all(torch.isfinite(g).all() for g in grads)
    assert np.isfinite(report["loss"])


def test_loss_config_round_trip_and_errors():
    cfg = LossConfig(lambda_a=0.3, use_foot=True, p_drop_text=0.2)
    assert LossConfig.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(ValueError, match="p_drop_music"):
        LossConfig(p_drop_music=1.5)
    with pytest.raises(ValueError, match="unknown keys"):
        LossConfig.from_dict({"lambda_z": 1})
    with pytest.raises(ValueError, match="motion"):
        training_loss(_Linear(66), {"motion": torch.zeros(2, 5, 60)}, NoiseSchedule(), Normalizer(np.zeros(66), np.ones(66)),
                      SMPL22, LossConfig())


def test_training_loss_shows_a_pin_input_model_the_true_values_of_random_pins(rigid_motion, schedule):
    """loss.p_pins: about that share of samples get a pin mask; the model sees x0's own values there, zeros
    elsewhere; a sample without pins sees an empty mask; a model without pin inputs refuses p_pins."""
    unet = pytest.importorskip("core.model")
    cfg = unet.UNetConfig(n_features=66, base_channels=8, channel_mults=(1, 1, 1, 1), time_embed_dim=16,
                          context_dim=16, n_heads=2, music_dim=80, text_dim=384, pin_input=True)
    torch.manual_seed(0)
    model = unet.MoFusionUNet(cfg)
    seen = {}
    forward = model.forward

    def spy(*a, **kw):
        seen.update(kw)
        return forward(*a, **kw)
    model.forward = spy
    batch, norm = _batch(rigid_motion, b=64)
    loss, report = training_loss(model, batch, schedule, norm, SMPL22, LossConfig(p_pins=0.5),
                                 torch.Generator().manual_seed(0))
    mask, values = seen["pin_mask"], seen["pin_values"]
    x0 = norm.normalize(batch["motion"].float()).transpose(1, 2)
    assert mask.shape == x0.shape and 0.3 < report["pinned"] < 0.7
    torch.testing.assert_close(values[mask], x0[mask])
    assert (values[~mask] == 0).all()
    loss.backward()
    assert model.pin_conv.weight.grad.abs().sum() > 0
    training_loss(model, batch, schedule, norm, SMPL22, LossConfig(), torch.Generator().manual_seed(0))
    assert not seen["pin_mask"].any()
    with pytest.raises(ValueError, match="pin_input"):
        training_loss(_Linear(66), batch, schedule, norm, SMPL22, LossConfig(p_pins=0.5))


def test_root_weight_counts_the_roots_channels_that_many_times():
    import torch

    from core.diffusion.losses import LossConfig, loss_breakdown
    from core.diffusion.schedule import NoiseSchedule
    from core.motion_repr import Normalizer
    from core.skeleton import SMPL22
    sched = NoiseSchedule()
    nz = Normalizer(np.zeros(66, np.float32), np.ones(66, np.float32))
    torch.manual_seed(0)
    x0 = torch.randn(2, 66, 16)
    t = torch.tensor([10, 900])
    noise = torch.randn(2, 66, 16)
    xt = sched.q_sample(x0, t, noise)
    wrong = x0.clone()
    wrong[:, :3] += 0.5                                      # only the root is off
    eps_hat = sched.eps_from_x0(xt, t, wrong)
    pos = torch.zeros(2, 16, 22, 3)
    one = loss_breakdown(noise, eps_hat, xt, t, pos, sched, nz, SMPL22, LossConfig(), "x0", x0=x0)["da"]
    many = loss_breakdown(noise, eps_hat, xt, t, pos, sched, nz, SMPL22, LossConfig(root_weight=49.0), "x0", x0=x0)["da"]
    torch.testing.assert_close(one, torch.full((2,), 0.25 * 3 / 66), atol=1e-4, rtol=1e-3)
    torch.testing.assert_close(many, 49.0 * one, atol=1e-4, rtol=1e-3)
    with pytest.raises(ValueError, match="root_weight"):
        LossConfig(root_weight=-1.0)
