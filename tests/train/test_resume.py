"""An interrupted training run resumes exactly where it stopped: same batches, same weights, same EMA."""
from __future__ import annotations

import csv

import numpy as np
import pytest
import torch

from core.data.dataset import PairedExample
from core.io.checkpoint import load_checkpoint
from core.testing import TINY_MODEL, rest_pose
from core.train.config import TrainConfig
from core.train.run import build_training_data
from core.train.trainer import Trainer


def _examples():
    rng = np.random.default_rng(0)
    out = []
    for k in range(5):
        n = 80
        pos = np.repeat(rest_pose()[None], n, axis=0)
        pos += 0.05 * np.sin(np.linspace(0, 8, n) + k)[:, None, None] * rng.standard_normal((1, 22, 3))
        mel = rng.standard_normal((int(np.ceil(n * 31.25 / 30)) + 2, 80)).astype(np.float32)
        out.append(PairedExample(positions=pos.astype(np.float32), texts=[], clip_name=f"c{k}", mel=mel))
    return out


def _cfg(**optim):
    model = dict(TINY_MODEL, text_dim=0, dropout=0.1)
    return TrainConfig.from_dict({
        "name": "resume-test", "model": model, "data": {"kind": "demo", "window": 32, "mirror_p": 0.5},
        "optim": {"steps": 6, "batch_size": 2, "lr": 1e-3, "warmup_steps": 2, "ema_decay": 0.9, "amp": False,
                  **optim},
        "run": {"seed": 3, "device": "cpu", "log_every": 1, "checkpoint_every": 3, "threads": 1},
    })


def _trainer(out, **optim):
    cfg = _cfg(**optim)
    return Trainer(cfg, out, build_training_data(cfg, out, examples=_examples()))


def test_a_cosine_schedule_anneals_to_lr_min_and_resumes_on_its_curve(tmp_path):
    """optim.lr_schedule "cosine": the warm-up, then a half cosine from lr to lr_min at the last step; a resumed
    run continues on the same curve (the logged lr of every step equals the uninterrupted run's)."""
    import math
    kw = {"steps": 6, "lr_schedule": "cosine", "lr_min": 1e-4}
    straight = _trainer(tmp_path / "a", **kw)
    straight.run(progress=False)
    first = _trainer(tmp_path / "b", **kw)
    first.run(steps=3, progress=False)
    _trainer(tmp_path / "b", **kw).run(progress=False)
    logged = [[float(r["lr"]) for r in csv.DictReader((tmp_path / d / "log.csv").read_text().splitlines())]
              for d in ("a", "b")]
    assert logged[0] == logged[1]
    # the log's row for step k holds the lr set after it, for step k + 1: warm-up over 2 steps, then the cosine
    # over the 4 steps after it, ending at lr_min
    want = [1e-3 * min(1.0, (k + 1) / 2) if k < 2 else
            1e-4 + (1e-3 - 1e-4) * 0.5 * (1 + math.cos(math.pi * min(1.0, (k - 2) / 4))) for k in range(1, 7)]
    np.testing.assert_allclose(logged[0], want, rtol=1e-3)     # the log keeps 6 digits
    assert logged[0][-1] == pytest.approx(1e-4) and max(logged[0]) == pytest.approx(1e-3)
    from core.train.config import ConfigError
    with pytest.raises(ConfigError, match="lr_schedule"):
        _cfg(lr_schedule="linear")
    with pytest.raises(ConfigError, match="lr_min"):
        _cfg(lr_min=1.0)


def test_resume_matches_uninterrupted_run(tmp_path):
    straight = _trainer(tmp_path / "a")
    straight.run(progress=False)

    first = _trainer(tmp_path / "b")
    first.run(steps=3, progress=False)               # "interrupted" after the step-3 checkpoint
    second = _trainer(tmp_path / "b")
    second.run(progress=False)                        # picks the run up from runs/b/state
    assert second.step == 6
    for (k, a), b in zip(straight.model.state_dict().items(), second.model.state_dict().values(), strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0, msg=f"weights differ after resume at {k}")
    for a, b in zip(straight.ema.state_dict().values(), second.ema.state_dict().values(), strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0)

    rows = list(csv.DictReader((tmp_path / "b" / "log.csv").read_text().splitlines()))
    assert [int(r["step"]) for r in rows] == [1, 2, 3, 4, 5, 6]          # the log continues, no duplicates
    assert (tmp_path / "b" / "loss_curve.png").stat().st_size > 1000
    assert (tmp_path / "b" / "tensorboard").is_dir()
    state, config, _ = load_checkpoint(tmp_path / "b" / "final")
    assert config["training"]["steps"] == 6 and config["model"]["text_dim"] == 0
    assert sorted(p.name for p in (tmp_path / "b" / "checkpoints").iterdir()) == ["step_0000003", "step_0000006"]


def test_a_new_run_can_start_from_a_checkpoint_with_new_layers(tmp_path):
    """run.init_from: the weights of a finished run start a new one; layers the checkpoint lacks (pin_input)
    start silent, so the new model begins exactly where the old one ended."""
    first = _trainer(tmp_path / "a")
    first.run(steps=2, progress=False)
    cfg = _cfg()
    cfg.model["pin_input"] = True
    cfg.run.init_from = str(tmp_path / "a" / "final")
    second = Trainer(cfg, tmp_path / "b", build_training_data(cfg, tmp_path / "b", examples=_examples()))
    second._init_from(cfg.run.init_from)
    assert second.init_missing and all(k.startswith("pin_") for k in second.init_missing)
    state, _, _ = load_checkpoint(tmp_path / "a" / "final")
    x, t = torch.randn(1, 66, 32), torch.tensor([400])
    first.ema.module.load_state_dict(state)
    with torch.no_grad():
        torch.testing.assert_close(second.model.eval()(x, t), first.ema.module.eval()(x, t))


def test_init_zero_silences_the_named_layers_of_the_loaded_weights(tmp_path):
    """run.init_zero: after init_from, the named parameters are zero (a pin_base model then starts from its
    interpolation); a name that matches nothing is refused."""
    from core.io.checkpoint import CheckpointError
    first = _trainer(tmp_path / "a")
    first.run(steps=1, progress=False)
    cfg = _cfg()
    cfg.run.init_from = str(tmp_path / "a" / "final")
    cfg.run.init_zero = ["out.2"]
    second = Trainer(cfg, tmp_path / "b", build_training_data(cfg, tmp_path / "b", examples=_examples()))
    second._init_from(cfg.run.init_from)
    assert second.init_zeroed == ["out.2.weight", "out.2.bias"]
    assert float(second.model.out[2].weight.detach().abs().max()) == 0.0
    assert float(second.model.init_conv.weight.detach().abs().max()) > 0.0          # the rest is loaded
    cfg.run.init_zero = ["no_such_layer"]
    third = Trainer(cfg, tmp_path / "c", build_training_data(cfg, tmp_path / "c", examples=_examples()))
    with pytest.raises(CheckpointError, match="names no parameter"):
        third._init_from(cfg.run.init_from)


def test_a_run_from_a_checkpoint_keeps_its_normaliser_when_the_data_moves_it(tmp_path):
    """New data beside the old (salsa beside the ballroom) fits another normaliser; a run from a checkpoint's
    weights works in that checkpoint's feature space, exports it, and keeps it when resumed after the starting
    checkpoint is gone."""
    import shutil
    first = _trainer(tmp_path / "a")
    first.run(steps=1, progress=False)
    _, start_config, _ = load_checkpoint(tmp_path / "a" / "final")
    moved = [PairedExample(positions=e.positions + np.float32([0.0, 0.3, 0.0]), texts=[], clip_name=e.clip_name,
                           mel=e.mel) for e in _examples()]
    cfg = _cfg(steps=1)
    cfg.run.init_from = str(tmp_path / "a" / "final")
    fitted = build_training_data(cfg, tmp_path / "b", examples=moved).normalizer
    assert not np.allclose(fitted.mean, start_config["normalization"]["mean"])      # the data did move it
    second = Trainer(cfg, tmp_path / "b", build_training_data(cfg, tmp_path / "b", examples=moved))
    np.testing.assert_allclose(second.data.normalizer.mean, start_config["normalization"]["mean"])
    second.run(progress=False)
    _, exported, _ = load_checkpoint(tmp_path / "b" / "final")
    assert exported["normalization"] == start_config["normalization"]
    shutil.rmtree(tmp_path / "a")
    again = Trainer(cfg, tmp_path / "b", build_training_data(cfg, tmp_path / "b", examples=moved))
    np.testing.assert_allclose(again.data.normalizer.mean, start_config["normalization"]["mean"])
