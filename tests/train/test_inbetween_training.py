"""The deterministic in-betweener learns what its Hermite base cannot show, and its run is a training run like
the diffusion model's: resumable, exported as files a pipeline opens."""
from __future__ import annotations

import shutil

import numpy as np
import pytest
import torch

from core.data.dataset import PairedExample
from core.io.inbetweener_file import has_inbetweener, load_inbetweener
from core.metrics.editing import inbetween_error
from core.model.unet import hermite_pins
from core.motion_repr import features_to_positions, positions_to_features
from core.testing import rest_pose
from core.train.config import ConfigError, TrainConfig
from core.train.inbetween_trainer import InbetweenTrainer, key_frames, solved_in_place
from core.train.run import build_training_data


def _examples(n_examples: int = 4, n: int = 200):
    out = []
    t = np.arange(n)
    for k in range(n_examples):
        pos = np.repeat(rest_pose()[None], n, axis=0).astype(np.float64)
        # every joint bobs on a 16-frame cycle, which keys every 8-16 frames cannot show to an interpolation
        pos[..., 1] += 0.06 * np.abs(np.sin(np.pi * t / 16 + k))[:, None]
        pos[..., 0] += 0.4 * np.sin(2 * np.pi * t / n + k)[:, None]
        out.append(PairedExample(positions=pos.astype(np.float32), texts=[], clip_name=f"c{k}"))
    return out


def _cfg(steps: int = 120, **run):
    return TrainConfig.from_dict({
        "name": "ib-test", "objective": "inbetween", "model": {"width": 32, "dilations": [1, 2, 4, 8, 16]},
        "data": {"kind": "demo", "window": 64, "mirror_p": 0.0},
        "optim": {"steps": steps, "batch_size": 8, "lr": 3e-3, "warmup_steps": 5, "ema_decay": 0.9, "amp": False},
        "run": {"seed": 0, "device": "cpu", "log_every": 10, "checkpoint_every": 1000, "threads": 1, **run}})


def _estimate(net, norm, real, keys):
    mask = np.zeros(real.shape[:2], bool)
    mask[keys] = True
    f = positions_to_features(real)
    x = torch.as_tensor(norm.normalize(f).T[None].astype(np.float32))
    fm = torch.as_tensor(np.repeat(mask, 3, 1).T[None].copy())
    with torch.no_grad():
        out = net(torch.where(fm, x, 0.0), fm)[0].T.numpy()
        base = hermite_pins(torch.where(fm, x, 0.0), fm)[0].T.numpy()
    return features_to_positions(norm.denormalize(out)), features_to_positions(norm.denormalize(base))


def test_the_inbetweener_learns_what_its_hermite_base_misses(tmp_path):
    cfg = _cfg()
    InbetweenTrainer(cfg, tmp_path, build_training_data(cfg, tmp_path, examples=_examples())).run(progress=False)
    assert has_inbetweener(tmp_path / "final")
    net, norm, config = load_inbetweener(tmp_path / "final")
    assert config["training"]["steps"] == 120 and config["model"]["width"] == 32
    real = _examples()[1].positions[:64].astype(np.float64)
    real = real - np.array([real[0, 0, 0], 0.0, real[0, 0, 2]])
    keys = np.r_[0:64:12, 63]
    learned, hermite = _estimate(net, norm, real, keys)
    np.testing.assert_allclose(learned[keys], real[keys], atol=1e-5)      # keys exact
    e_net, e_base = inbetween_error(learned, real, keys), inbetween_error(hermite, real, keys)
    assert e_base > 0.01                                                    # the bounce is there to be learnt
    assert e_net < 0.7 * e_base, (e_net, e_base)


def test_an_interrupted_inbetweener_run_resumes(tmp_path):
    def trainer(out):
        cfg = _cfg(steps=6, checkpoint_every=3)
        return InbetweenTrainer(cfg, out, build_training_data(cfg, tmp_path, examples=_examples(2, 80)))
    straight = trainer(tmp_path / "straight")
    straight.run(progress=False)
    trainer(tmp_path / "run").run(steps=3, progress=False)
    second = trainer(tmp_path / "run")
    second.run(progress=False)
    assert second.step == 6
    for a, b in zip(straight.model.state_dict().values(), second.model.state_dict().values(), strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0)


def test_training_keys_are_whole_poses_with_both_ends():
    rng = np.random.default_rng(0)
    for kind in ("every", "irregular", "transition"):
        for _ in range(20):
            k = key_frames(100, rng, kind)
            assert k[0] and k[-1] and 2 <= k.sum() < 100
    with pytest.raises(ValueError, match="unknown key kind 'seedless'"):
        key_frames(100, rng, "seedless")


def test_crops_are_solved_where_the_sampler_solves_them():
    feats = torch.zeros(2, 5, 66)
    feats[..., 0] = torch.arange(5.0) + 1.0           # the root walks along x
    feats[..., 1] = 0.9
    slots = torch.zeros(2, 5, 22, dtype=torch.bool)
    slots[0, 2] = True                                  # first pinned root at frame 2
    out = solved_in_place(feats, slots)
    assert out[0, 2, 0] == 0.0 and out[0, 0, 0] == -2.0 and out[0, 2, 1] == pytest.approx(0.9)   # height kept
    torch.testing.assert_close(out[1], feats[1])      # nothing pinned: left alone


def test_bad_inbetweener_configs_are_named():
    with pytest.raises(ConfigError, match="objective must be one of diffusion, inbetween"):
        TrainConfig.from_dict({"objective": "regression"})
    cfg = TrainConfig.from_dict({"objective": "inbetween", "model": {"widht": 32}, "data": {"window": 32},
                                 "run": {"device": "cpu", "threads": 1}})
    data = build_training_data(cfg, "/nonexistent", examples=_examples(1, 64))
    with pytest.raises(ConfigError, match="widht"):
        InbetweenTrainer(cfg, "/nonexistent", data)


def test_a_run_from_another_inbetweener_starts_from_its_weights_and_its_normaliser(tmp_path):
    first = _cfg(steps=4)
    InbetweenTrainer(first, tmp_path / "a", build_training_data(first, tmp_path, examples=_examples(2, 80))).run(
        progress=False)
    _, shipped_norm, _ = load_inbetweener(tmp_path / "a" / "final")
    moved = [PairedExample(positions=e.positions + np.float32([0.0, 0.3, 0.0]), texts=[], clip_name=e.clip_name)
             for e in _examples(2, 80)]                            # another corpus: its own fitted means differ
    cfg = _cfg(steps=1, init_from=str(tmp_path / "a" / "final"))
    trainer = InbetweenTrainer(cfg, tmp_path / "b", build_training_data(cfg, tmp_path, examples=moved))
    np.testing.assert_array_equal(trainer.data.normalizer.mean, shipped_norm.mean)
    trainer._init_from(cfg.run.init_from)
    start, _, _ = load_inbetweener(tmp_path / "a" / "final")
    for name, p in start.state_dict().items():
        torch.testing.assert_close(trainer.model.state_dict()[name], p, rtol=0, atol=0)
    # resumed after the starting in-betweener was replaced: the run keeps the normaliser it started with
    shutil.rmtree(tmp_path / "a")
    again = InbetweenTrainer(cfg, tmp_path / "b", build_training_data(cfg, tmp_path, examples=moved))
    np.testing.assert_array_equal(again.data.normalizer.mean, shipped_norm.mean)


def test_a_run_from_an_inbetweener_of_another_shape_is_refused(tmp_path):
    first = _cfg(steps=2)
    InbetweenTrainer(first, tmp_path / "a", build_training_data(first, tmp_path, examples=_examples(2, 80))).run(
        progress=False)
    cfg = TrainConfig.from_dict({**_cfg().to_dict(), "model": {"width": 16, "dilations": [1, 2]},
                                 "run": {**_cfg().to_dict()["run"], "init_from": str(tmp_path / "a" / "final")}})
    with pytest.raises(ConfigError, match="shapes must match"):
        InbetweenTrainer(cfg, tmp_path / "b", build_training_data(cfg, tmp_path, examples=_examples(2, 80)))
