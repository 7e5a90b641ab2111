"""The training step on real data: a tiny model fits one real dance clip, its losses falling within seconds."""
from __future__ import annotations

import numpy as np
import torch

from core.data.loaders import load_motion
from core.diffusion import LossConfig, NoiseSchedule, training_loss
from core.model import MoFusionUNet, UNetConfig
from core.motion_repr import Normalizer, positions_to_features
from core.skeleton import SMPL22


def test_tiny_model_fits_one_real_clip(shared_data):
    clip = load_motion(shared_data / "motion" / "deepmimic" / "humanoid3d_dance_a.txt", fps=30)
    pos = clip.positions[:48]
    feats = positions_to_features(pos).astype(np.float32)
    norm = Normalizer.fit(feats)
    torch.manual_seed(0)
    model = MoFusionUNet(UNetConfig(n_features=66, base_channels=32, channel_mults=(1, 2, 2, 2), kernel_size=3,
                                    time_embed_dim=64, context_dim=32, n_heads=2, dropout=0.0,
                                    music_dim=0, text_dim=0, eps_skip=True))
    model.set_noise_schedule(NoiseSchedule().alphas_cumprod)
    schedule = NoiseSchedule()
    cfg = LossConfig(p_drop_music=0.0, p_drop_text=0.0)
    batch = {"motion": torch.from_numpy(feats)[None].repeat(8, 1, 1)}
    # a fixed probe set of timesteps and noises to compare before and after
    g = torch.Generator().manual_seed(1)
    probe_t = torch.tensor([10, 50, 100, 200, 300, 400, 600, 800])
    probe_noise = torch.randn(8, 66, 48, generator=g)

    def probe():
        model.eval()
        with torch.no_grad():
            loss, terms = training_loss(model, batch, schedule, norm, SMPL22, cfg, t=probe_t, noise=probe_noise)
        model.train()
        return loss.item(), terms["m"]

    before, m_before = probe()
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    for _ in range(200):
        loss, _ = training_loss(model, batch, schedule, norm, SMPL22, cfg, generator=g)
        opt.zero_grad()
        loss.backward()
        opt.step()
    after, m_after = probe()
    assert np.isfinite(after)
    assert after < 0.8 * before, (before, after)
    assert m_after < 0.1 * m_before, (m_before, m_after)     # the M0_hat reconstruction (metres) improves too
