"""Every training config the repository ships loads and describes a model that builds: a renamed key or a
typo in configs/ would otherwise surface only when someone starts a long run."""
from __future__ import annotations

from pathlib import Path

import pytest

from core.model import MoFusionUNet, UNetConfig
from core.skeleton import get_skeleton
from core.train.config import TrainConfig

CONFIG_DIR = Path(__file__).resolve().parents[2] / "configs"
CONFIGS = sorted(CONFIG_DIR.rglob("*.json"))


def test_the_repository_ships_the_demo_configs():
    names = {p.name for p in CONFIGS}
    assert {"demo.json", "demo_continue.json", "aistpp.json", "humanml3d.json"} <= names


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: str(p.relative_to(p.parents[1])))
def test_a_shipped_config_loads_and_its_model_builds(path):
    cfg = TrainConfig.load(path)
    skel = get_skeleton(cfg.skeleton)
    if cfg.objective == "inbetween":
        from core.model.inbetweener import Inbetweener, InbetweenerConfig
        net = Inbetweener(InbetweenerConfig(n_features=3 * skel.n_joints, **cfg.model))
        assert sum(p.numel() for p in net.parameters()) > 0
        return
    ucfg = UNetConfig(n_features=3 * skel.n_joints, **cfg.model)
    assert MoFusionUNet(ucfg).n_parameters() > 0


def test_continuing_the_bundled_model_starts_from_its_weights_with_the_demo_recipe():
    demo = TrainConfig.load(CONFIG_DIR / "demo.json").to_dict()
    cont = TrainConfig.load(CONFIG_DIR / "demo_continue.json").to_dict()
    assert cont["run"].pop("init_from") == "assets/demo_model"
    assert cont["run"].pop("init_zero") == []           # the shipped output layer is kept, not zeroed again
    demo["run"].pop("init_from"), demo["run"].pop("init_zero")
    cont.pop("name"), demo.pop("name")
    assert cont == demo
